//! Cells of the plane at the planning height, labelled for the body with proofs
//! (Latombe's approximate cell decomposition: EMPTY / FULL / MIXED).
//!
//! * [`CellLabel::Free`]: every state in the cell keeps more than `R` from every
//!   possibly forbidden point: each region answered [`BoxVerdict::Allowed`] on the cell
//!   grown by `R` (plus [`SLACK`]) horizontally and over the body's band vertically, and
//!   every static shape is farther than the half-diagonal plus `R` from the centre.
//! * [`CellLabel::Blocked`]: every state in the cell is closer than `R` to a point that
//!   is certainly forbidden: a box on which a region answered `Forbidden` lies within
//!   `R` of all four corners (distance to a box is convex, so the corners bound the
//!   whole cell), or (sphere body) a convex static shape does.
//! * [`CellLabel::Mixed`]: neither was proved.

use serde::Serialize;

use crate::body::Body;
use crate::geometry::{Aabb, Point};
use crate::region::{BoxVerdict, Region};
use crate::shape::Shape;

/// Metres added to every "keeps away" test and taken from every "too close" test. It
/// covers the rounding of distances and of segment clipping, and makes every point
/// within `SLACK` of a free cell safe as well (see [`crate::certified`]).
pub const SLACK: f64 = 1e-9;

/// A closed rectangle `[x0, x1] × [y0, y1]` of the plane.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rect {
    /// Lowest x.
    pub x0: f64,
    /// Highest x.
    pub x1: f64,
    /// Lowest y.
    pub y0: f64,
    /// Highest y.
    pub y1: f64,
}

impl Rect {
    /// The longer side.
    pub fn size(&self) -> f64 {
        (self.x1 - self.x0).max(self.y1 - self.y0)
    }
    /// Half the diagonal: every point is this close to the centre.
    pub fn half_diag(&self) -> f64 {
        0.5 * (self.x1 - self.x0).hypot(self.y1 - self.y0)
    }
    /// The middle point.
    pub fn centre(&self) -> (f64, f64) {
        (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))
    }
    /// The four corners.
    pub fn corners(&self) -> [(f64, f64); 4] {
        [
            (self.x0, self.y0),
            (self.x1, self.y0),
            (self.x0, self.y1),
            (self.x1, self.y1),
        ]
    }
    /// Does the closed rectangle hold `(x, y)`?
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.x0 <= x && x <= self.x1 && self.y0 <= y && y <= self.y1
    }
    /// Euclidean distance from `(x, y)` to the rectangle (0 inside).
    pub fn distance(&self, x: f64, y: f64) -> f64 {
        let dx = (self.x0 - x).max(x - self.x1).max(0.0);
        let dy = (self.y0 - y).max(y - self.y1).max(0.0);
        dx.hypot(dy)
    }
    /// The box over the rectangle grown by `r`, from `z0` to `z1`.
    pub fn to_box(&self, r: f64, z0: f64, z1: f64) -> Aabb {
        Aabb {
            min: Point::new(self.x0 - r, self.y0 - r, z0),
            max: Point::new(self.x1 + r, self.y1 + r, z1),
        }
    }
    /// The four quadrants (they share their edges exactly: the midpoints are computed once).
    pub fn split4(&self) -> [Rect; 4] {
        let (mx, my) = self.centre();
        [
            Rect {
                x0: self.x0,
                x1: mx,
                y0: self.y0,
                y1: my,
            },
            Rect {
                x0: mx,
                x1: self.x1,
                y0: self.y0,
                y1: my,
            },
            Rect {
                x0: self.x0,
                x1: mx,
                y0: my,
                y1: self.y1,
            },
            Rect {
                x0: mx,
                x1: self.x1,
                y0: my,
                y1: self.y1,
            },
        ]
    }
    /// The largest distance from a corner of `self` to `other`: an upper bound on the
    /// distance from any point of `self` to `other` (the distance to a convex set is convex).
    pub fn max_corner_distance(&self, other: &Rect) -> f64 {
        self.corners()
            .iter()
            .map(|&(x, y)| other.distance(x, y))
            .fold(0.0, f64::max)
    }
}

/// A cell's label. See the module docs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CellLabel {
    /// Every state in it is proved safe.
    Free,
    /// Every state in it is proved unsafe.
    Blocked,
    /// Not decided at this size.
    Mixed,
}

/// Why a cell (or a point) is proved unsafe.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Blocker {
    /// The region answered Forbidden on `forbidden`, which is within `R` of every state.
    Region {
        /// The region's name.
        name: String,
        /// A box of certainly forbidden points.
        forbidden: Aabb,
    },
    /// A static shape is within `R` of every state.
    Shape {
        /// The shape's name.
        name: String,
    },
}

/// Labels cells against regions and static shapes, counting box queries.
pub struct Labeller<'r, 'a> {
    /// The regions (static shapes can also come in as regions).
    pub regions: &'r mut [&'a mut dyn Region],
    /// Static shapes with exact distances.
    pub shapes: &'r [(String, Shape)],
    /// The robot's body.
    pub body: Body,
    /// The planning height (the sphere's centre height).
    pub planning_height: f64,
    /// Smallest box the search for a forbidden box goes down to.
    pub probe_min: f64,
    /// Box queries allowed per region in one search for a forbidden box.
    pub probe_budget: usize,
    /// Box queries asked so far.
    pub box_queries: usize,
}

impl Labeller<'_, '_> {
    /// The heights a state's body reaches, widened by [`SLACK`].
    pub fn band(&self) -> (f64, f64) {
        let (a, b) = self.body.z_band(self.planning_height, self.body.radius());
        (a - SLACK, b + SLACK)
    }

    /// Static shapes keep more than `R` from every state in `c`.
    fn shapes_clear(&self, c: &Rect) -> bool {
        let r = self.body.radius();
        let (cx, cy) = c.centre();
        match self.body {
            Body::Sphere { .. } => {
                let p = Point::new(cx, cy, self.planning_height);
                let need = c.half_diag() + r + SLACK;
                self.shapes.iter().all(|(_, s)| s.distance(&p) > need)
            }
            Body::Cylinder { z_min, z_max, .. } => {
                // Every point near a state lies in the ball around the band's middle of
                // radius sqrt((hd + R)^2 + (band/2)^2).
                let p = Point::new(cx, cy, 0.5 * (z_min + z_max));
                let need = (c.half_diag() + r + SLACK).hypot(0.5 * (z_max - z_min)) + SLACK;
                self.shapes.iter().all(|(_, s)| s.distance(&p) > need)
            }
        }
    }

    /// A static shape within `R` of every point of `c` (sphere body, convex shapes only).
    fn shape_blocker(&self, c: &Rect) -> Option<Blocker> {
        let Body::Sphere { radius } = self.body else {
            return None;
        };
        for (name, s) in self.shapes {
            if matches!(s, Shape::Mesh { .. }) {
                continue;
            }
            let worst = c
                .corners()
                .iter()
                .map(|&(x, y)| s.distance(&Point::new(x, y, self.planning_height)))
                .fold(0.0, f64::max);
            if worst < radius - SLACK {
                return Some(Blocker::Shape { name: name.clone() });
            }
        }
        None
    }

    /// The largest distance from a corner of `c` (a state) to the box `b` in the
    /// body's metric: 3D from the planning height for the sphere, horizontal for the
    /// cylinder (whose search boxes stay inside its band). Distance to a box is convex,
    /// so it bounds every state of `c`.
    fn reach(&self, c: &Rect, b: &Aabb) -> f64 {
        let s = Rect {
            x0: b.min.x,
            x1: b.max.x,
            y0: b.min.y,
            y1: b.max.y,
        };
        let d2 = c.max_corner_distance(&s);
        match self.body {
            Body::Sphere { .. } => {
                let h = self.planning_height;
                d2.hypot((b.min.z - h).max(h - b.max.z).max(0.0))
            }
            Body::Cylinder { .. } => d2,
        }
    }

    /// Searches each region for a certainly forbidden box closer than `R` to every
    /// state of `c` (the body's metric): depth first, nearest half first, halving the
    /// longest side down to `probe_min`, at most `probe_budget` queries per region.
    pub fn region_blocker(&mut self, c: &Rect) -> Option<Blocker> {
        let all = vec![false; self.regions.len()];
        self.region_blocker_skipping(c, &all)
    }

    /// [`Labeller::region_blocker`] without the regions marked in `skip` (those that
    /// already allowed the whole neighbourhood of `c`, so cannot block it).
    fn region_blocker_skipping(&mut self, c: &Rect, skip: &[bool]) -> Option<Blocker> {
        let r = self.body.radius() - SLACK;
        if r <= 0.0 {
            return None;
        }
        // A blocking box must be within r of the far corners: inside this rectangle,
        // and at heights the body reaches.
        let (x0, x1, y0, y1) = (c.x1 - r, c.x0 + r, c.y1 - r, c.y0 + r);
        if x0 > x1 || y0 > y1 {
            return None;
        }
        let (z0, z1) = match self.body {
            Body::Sphere { .. } => (self.planning_height - r, self.planning_height + r),
            Body::Cylinder { z_min, z_max, .. } => (z_min, z_max),
        };
        let area = Aabb {
            min: Point::new(x0, y0, z0),
            max: Point::new(x1, y1, z1),
        };
        for k in 0..self.regions.len() {
            if skip.get(k) == Some(&true) {
                continue;
            }
            let mut stack = vec![area];
            let mut asked = 0;
            while let Some(b) = stack.pop() {
                if asked >= self.probe_budget {
                    break;
                }
                if self.reach(c, &b) >= r {
                    continue;
                }
                asked += 1;
                self.box_queries += 1;
                match self.regions[k].classify_boxes(&[b])[0] {
                    BoxVerdict::Forbidden => {
                        return Some(Blocker::Region {
                            name: self.regions[k].name().to_string(),
                            forbidden: b,
                        })
                    }
                    BoxVerdict::Allowed => {}
                    BoxVerdict::Unknown => {
                        let e = b.size();
                        let ax = if e.x >= e.y && e.x >= e.z {
                            0
                        } else if e.y >= e.z {
                            1
                        } else {
                            2
                        };
                        if e[ax] / 2.0 >= self.probe_min {
                            let mid = 0.5 * (b.min[ax] + b.max[ax]);
                            let (mut lo, mut hi) = (b, b);
                            lo.max[ax] = mid;
                            hi.min[ax] = mid;
                            // Pop the nearer half first.
                            if self.reach(c, &lo) <= self.reach(c, &hi) {
                                stack.extend([hi, lo]);
                            } else {
                                stack.extend([lo, hi]);
                            }
                        }
                    }
                }
            }
        }
        None
    }

    /// Why the state at `(x, y)` is proved unsafe, if it is.
    pub fn point_blocker(&mut self, x: f64, y: f64) -> Option<Blocker> {
        let c = Rect {
            x0: x,
            x1: x,
            y0: y,
            y1: y,
        };
        self.shape_blocker(&c).or_else(|| self.region_blocker(&c))
    }

    /// Labels a batch of cells (one box query per region per cell for freedom, then a
    /// search for a blocker in the cells that are not free).
    pub fn label(&mut self, cells: &[Rect]) -> Vec<(CellLabel, Option<Blocker>)> {
        let r = self.body.radius() + SLACK;
        let (z0, z1) = self.band();
        let mut free: Vec<bool> = cells.iter().map(|c| self.shapes_clear(c)).collect();
        // allowed[i][k]: region k allowed the whole neighbourhood of cell i.
        let mut allowed = vec![vec![false; self.regions.len()]; cells.len()];
        let boxes: Vec<Aabb> = cells.iter().map(|c| c.to_box(r, z0, z1)).collect();
        for (k, reg) in self.regions.iter_mut().enumerate() {
            self.box_queries += boxes.len();
            let v = reg.classify_boxes(&boxes);
            for (i, (a, f)) in allowed.iter_mut().zip(free.iter_mut()).enumerate() {
                a[k] = v.get(i) == Some(&BoxVerdict::Allowed);
                *f &= a[k];
            }
        }
        cells
            .iter()
            .zip(free)
            .zip(allowed)
            .map(|((c, f), skip)| {
                if f {
                    return (CellLabel::Free, None);
                }
                match self
                    .shape_blocker(c)
                    .or_else(|| self.region_blocker_skipping(c, &skip))
                {
                    Some(b) => (CellLabel::Blocked, Some(b)),
                    None => (CellLabel::Mixed, None),
                }
            })
            .collect()
    }
}
