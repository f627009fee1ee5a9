//! Cells of the plane at the planning height, labelled for the body with proofs
//! (Latombe's approximate cell decomposition: EMPTY / FULL / MIXED).
//!
//! * [`CellLabel::Free`]: every state in the cell keeps more than `R` from every
//!   possibly forbidden point: each region allows every point within `R` (plus
//!   [`SLACK`]) of the cell horizontally, over the body's band vertically (it answered
//!   [`BoxVerdict::Allowed`] on the cell grown by `R` as a square, or on boxes covering
//!   the rounded rectangle of those points: [`rounded_allowed`]), and every static shape
//!   is farther than the half-diagonal plus `R` from the centre.
//! * [`CellLabel::Blocked`]: every state in the cell is closer than `R` to a point that
//!   is certainly forbidden: a box on which a region answered `Forbidden` (it may be
//!   thin, or a plane: see [`Labeller::region_blocker`]) lies within `R` of all four corners (distance to a box is convex, so the corners bound the
//!   whole cell), or a static shape's distance at the centre plus the half-diagonal
//!   is below `R` (distance is 1-Lipschitz).
//! * [`CellLabel::Mixed`]: neither was proved.

use serde::Serialize;

use crate::body::Body;
use crate::geometry::{Aabb, Point};
use crate::region::{BoxVerdict, Region};
use crate::statics::Statics;

/// Metres added to every "keeps away" test and taken from every "too close" test. It
/// covers the rounding of distances and of segment clipping, and makes every point
/// within `SLACK` of a free cell safe as well (see [`crate::certified`]).
pub const SLACK: f64 = 1e-9;

/// `sqrt(dx² + dy²)`: as exact as `hypot` within an ulp at world scales (where
/// nothing overflows) and several times faster; [`SLACK`] covers the ulp.
#[inline]
pub fn dist(dx: f64, dy: f64) -> f64 {
    (dx * dx + dy * dy).sqrt()
}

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
        0.5 * dist(self.x1 - self.x0, self.y1 - self.y0)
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
        dist(dx, dy)
    }
    /// The box's footprint: its x-y rectangle.
    pub fn footprint(b: &Aabb) -> Rect {
        Rect {
            x0: b.min.x,
            x1: b.max.x,
            y0: b.min.y,
            y1: b.max.y,
        }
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

/// The finest angle [`rounded_allowed`] cuts a corner's quarter disk into.
const MIN_ARC: f64 = std::f64::consts::FRAC_PI_2 / 256.0;

/// Box queries per cell and region that [`rounded_allowed`] may ask of a cell no larger
/// than an eighth of the reach; larger cells get a quarter of it (they are split before
/// a fine cover would pay off, and most of the cost is in cells that cannot pass).
pub const ROUNDED_BUDGET: usize = 128;

fn rounded_budget(c: &Rect, r: f64) -> usize {
    if c.size() <= r / 8.0 {
        ROUNDED_BUDGET
    } else {
        ROUNDED_BUDGET / 4
    }
}

/// A piece of the points within `r` of a cell.
#[derive(Clone, Copy, Debug)]
enum Reach {
    /// A box inside the rounded rectangle (a part of the cross).
    Inside(Rect),
    /// The points of the quarter disk round corner `(x, y)` on the side `(sx, sy)` at
    /// angles `a..b` from the x axis, held in the box from the corner to
    /// `(x + sx r cos a, y + sy r sin b)`: a point at angle t in `a..b` and radius at
    /// most `r` is at most `r cos t <= r cos a` across and `r sin t <= r sin b` up.
    Arc {
        x: f64,
        y: f64,
        sx: f64,
        sy: f64,
        a: f64,
        b: f64,
    },
}

impl Reach {
    fn rect(&self, r: f64) -> Rect {
        match *self {
            Reach::Inside(rect) => rect,
            Reach::Arc { x, y, sx, sy, a, b } => {
                let (x2, y2) = (x + sx * r * a.cos(), y + sy * r * b.sin());
                Rect {
                    x0: x.min(x2),
                    x1: x.max(x2),
                    y0: y.min(y2),
                    y1: y.max(y2),
                }
            }
        }
    }

    /// Smaller pieces holding the same points, if it may still be cut. A box of the
    /// cross is not: all of it is within reach, so a region that does not allow it
    /// almost always forbids some point of it, and cutting would only spend queries.
    fn split(&self) -> Option<Vec<Reach>> {
        match *self {
            Reach::Arc { x, y, sx, sy, a, b } if (b - a) / 2.0 >= MIN_ARC => {
                let m = 0.5 * (a + b);
                Some(vec![
                    Reach::Arc {
                        x,
                        y,
                        sx,
                        sy,
                        a,
                        b: m,
                    },
                    Reach::Arc {
                        x,
                        y,
                        sx,
                        sy,
                        a: m,
                        b,
                    },
                ])
            }
            Reach::Inside(_) | Reach::Arc { .. } => None,
        }
    }
}

/// Which of `cells` have every point within `r` of them (horizontally, at heights `z0`
/// to `z1`) allowed by `region`, though the square of side `cell + 2r` may not be.
/// Those points (a rounded rectangle) are a cross of two boxes (the cell grown by `r`
/// along x, and along y) and four quarter disks at the corners, each held by boxes
/// that hug its arc ([`Reach::Arc`]); a piece that is not Allowed is cut (an arc into
/// halves of its angle; a box of the cross is not cut), and the cell passes when every
/// piece is Allowed before an arc of [`MIN_ARC`] or more than its budget of queries
/// ([`ROUNDED_BUDGET`]) is needed. A diagonal corridor only a little wider
/// than the body's disk needs this: the square's corners reach `0.41 r` past the disk.
/// All cells' pieces of a level go to the region in one batch. `queries` counts the
/// box queries.
pub fn rounded_allowed(
    region: &mut dyn Region,
    cells: &[Rect],
    r: f64,
    (z0, z1): (f64, f64),
    queries: &mut usize,
) -> Vec<bool> {
    let mut ok = vec![true; cells.len()];
    let mut asked = vec![0usize; cells.len()];
    // The cross first: when it is not allowed (most cells near a region's boundary) the
    // corners are never asked.
    let mut level: Vec<(usize, Reach)> = Vec::new();
    for (i, c) in cells.iter().enumerate() {
        let inside =
            |x0: f64, x1: f64, y0: f64, y1: f64| (i, Reach::Inside(Rect { x0, x1, y0, y1 }));
        level.push(inside(c.x0 - r, c.x1 + r, c.y0, c.y1));
        level.push(inside(c.x0, c.x1, c.y0 - r, c.y1 + r));
    }
    let corners = |i: usize, c: &Rect, out: &mut Vec<(usize, Reach)>| {
        for (x, sx) in [(c.x0, -1.0), (c.x1, 1.0)] {
            for (y, sy) in [(c.y0, -1.0), (c.y1, 1.0)] {
                let (a, b) = (0.0, std::f64::consts::FRAC_PI_2);
                out.push((i, Reach::Arc { x, y, sx, sy, a, b }));
            }
        }
    };
    let mut cross = true;
    while !level.is_empty() {
        for &(i, _) in &level {
            asked[i] += 1;
            if asked[i] > rounded_budget(&cells[i], r) {
                ok[i] = false;
            }
        }
        level.retain(|&(i, _)| ok[i]);
        if level.is_empty() {
            break;
        }
        let boxes: Vec<Aabb> = level
            .iter()
            .map(|(_, p)| p.rect(r).to_box(0.0, z0, z1))
            .collect();
        *queries += boxes.len();
        let mut next = Vec::new();
        for (&(i, piece), v) in level.iter().zip(region.classify_boxes(&boxes)) {
            match v {
                BoxVerdict::Allowed => {}
                BoxVerdict::Forbidden => ok[i] = false,
                BoxVerdict::Unknown => match piece.split() {
                    Some(parts) => next.extend(parts.into_iter().map(|p| (i, p))),
                    None => ok[i] = false,
                },
            }
        }
        if cross {
            cross = false;
            for (i, c) in cells.iter().enumerate() {
                if ok[i] {
                    corners(i, c, &mut next);
                }
            }
        }
        next.retain(|&(i, _)| ok[i]);
        level = next;
    }
    ok
}

/// Box queries per cell, region and axis in the slab search for blockers.
pub const SLAB_BUDGET: usize = 28;

/// The number in `lo..=hi` with the fewest decimal digits (0 or an integer when there
/// is one, else one decimal, two, ...; the middle when none has 15 or fewer): where a
/// predicate written by hand puts a threshold such as `x == 0.5`.
pub fn simplest_in(lo: f64, hi: f64) -> f64 {
    if lo <= 0.0 && 0.0 <= hi {
        return 0.0;
    }
    for digits in 0..=15 {
        let scale = 10f64.powi(digits);
        // The one nearest zero with this many digits.
        let n = if lo > 0.0 {
            (lo * scale).ceil()
        } else {
            (hi * scale).floor()
        };
        for m in [n - 1.0, n, n + 1.0] {
            let v = m / scale;
            if lo <= v && v <= hi {
                return v;
            }
        }
    }
    0.5 * (lo + hi)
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
    statics: &'r Statics,
    /// The robot's body.
    pub body: Body,
    /// The planning height (the sphere's centre height).
    pub planning_height: f64,
    /// Smallest box the search for a forbidden box goes down to.
    pub probe_min: f64,
    /// Box queries allowed per region in one search for a forbidden box.
    pub probe_budget: usize,
    /// The same for the first search when a cell is labelled: most blockers are found
    /// within a few queries, and a cell a route needs gets the full search later
    /// ([`Labeller::deep_blockers`]).
    pub quick_budget: usize,
    /// Box queries asked so far.
    pub box_queries: usize,
    /// Search the regions for blockers of cells that are not free, and cover the
    /// rounded reach of cells whose grown square is not allowed (off: such cells are
    /// MIXED unless a static shape blocks them; always sound, cheaper when only a
    /// shorter path is at stake, as when tightening a found one).
    pub search_blockers: bool,
}

impl<'r, 'a> Labeller<'r, 'a> {
    /// A labeller for the body and planning height `statics` were prepared for (probe
    /// settings as in [`crate::certified::CertifiedConfig`]).
    pub fn new(
        regions: &'r mut [&'a mut dyn Region],
        statics: &'r Statics,
        probe_min: f64,
        probe_budget: usize,
        quick_budget: usize,
    ) -> Labeller<'r, 'a> {
        Labeller {
            regions,
            statics,
            body: statics.body(),
            planning_height: statics.planning_height(),
            probe_min,
            probe_budget,
            quick_budget: quick_budget.min(probe_budget),
            box_queries: 0,
            search_blockers: true,
        }
    }
}

impl Labeller<'_, '_> {
    /// The heights a state's body reaches, widened by [`SLACK`].
    pub fn band(&self) -> (f64, f64) {
        let (a, b) = self.body.z_band(self.planning_height, self.body.radius());
        (a - SLACK, b + SLACK)
    }

    /// Static shapes keep more than `R` from every state in `c`: the distance at the
    /// centre exceeds the half-diagonal plus `R`.
    fn shapes_clear(&self, c: &Rect) -> bool {
        let (cx, cy) = c.centre();
        let need = c.half_diag() + self.body.radius() + SLACK;
        self.statics.all_farther(cx, cy, need)
    }

    /// A static shape within `R` of every state of `c`: the distance at the centre plus
    /// the half-diagonal is below `R` (the distance is 1-Lipschitz).
    fn shape_blocker(&self, c: &Rect) -> Option<Blocker> {
        let (cx, cy) = c.centre();
        let room = self.body.radius() - SLACK - c.half_diag();
        if room <= 0.0 {
            return None;
        }
        self.statics
            .first_closer(cx, cy, room)
            .map(|i| Blocker::Shape {
                name: self.statics.name(i).to_string(),
            })
    }

    /// The largest distance from a corner of `c` (a state) to the box `b` in the
    /// body's metric: 3D from the planning height for the sphere, horizontal for the
    /// cylinder (whose search boxes stay inside its band). Distance to a box is convex,
    /// so it bounds every state of `c`.
    fn reach(&self, c: &Rect, b: &Aabb) -> f64 {
        let s = Rect::footprint(b);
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
        let all = vec![vec![false; self.regions.len()]];
        self.region_blockers(std::slice::from_ref(c), &all, self.probe_budget)
            .remove(0)
    }

    /// [`Labeller::region_blocker`] for many cells at once, without the regions marked
    /// in `skip[i]` for cell `i` (those that allowed the whole neighbourhood of the
    /// cell, so cannot block it). Each cell's search is the same depth-first search;
    /// the searches advance in lockstep so that each step asks a region about one box
    /// of every cell in a single batch (a box query crosses into the sandbox).
    fn region_blockers(
        &mut self,
        cells: &[Rect],
        skip: &[Vec<bool>],
        budget: usize,
    ) -> Vec<Option<Blocker>> {
        let mut found: Vec<Option<Blocker>> = vec![None; cells.len()];
        let r = self.body.radius() - SLACK;
        if r <= 0.0 {
            return found;
        }
        let (z0, z1) = self.blocker_band(r);
        // A blocking box must be within r of the far corners: inside this rectangle,
        // and at heights the body reaches.
        let area = |c: &Rect| {
            let (x0, x1, y0, y1) = (c.x1 - r, c.x0 + r, c.y1 - r, c.y0 + r);
            (x0 <= x1 && y0 <= y1).then(|| Aabb {
                min: Point::new(x0, y0, z0),
                max: Point::new(x1, y1, z1),
            })
        };
        for k in 0..self.regions.len() {
            // (cell, its stack, queries asked)
            let mut searches: Vec<(usize, Vec<Aabb>, usize)> = cells
                .iter()
                .enumerate()
                .filter(|(i, _)| found[*i].is_none() && skip[*i].get(k) != Some(&true))
                .filter_map(|(i, c)| area(c).map(|a| (i, vec![a], 0)))
                .collect();
            loop {
                let mut batch = Vec::new();
                let mut owners = Vec::new();
                for (si, (i, stack, asked)) in searches.iter_mut().enumerate() {
                    if found[*i].is_some() || *asked >= budget {
                        continue;
                    }
                    while let Some(b) = stack.pop() {
                        if self.reach(&cells[*i], &b) < r {
                            batch.push(b);
                            owners.push(si);
                            *asked += 1;
                            break;
                        }
                    }
                }
                if batch.is_empty() {
                    break;
                }
                self.box_queries += batch.len();
                let verdicts = self.regions[k].classify_boxes(&batch);
                for ((b, si), v) in batch.into_iter().zip(owners).zip(verdicts) {
                    let i = searches[si].0;
                    match v {
                        BoxVerdict::Forbidden => {
                            found[i] = Some(Blocker::Region {
                                name: self.regions[k].name().to_string(),
                                forbidden: b,
                            });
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
                                let c = &cells[i];
                                if self.reach(c, &lo) <= self.reach(c, &hi) {
                                    searches[si].1.extend([hi, lo]);
                                } else {
                                    searches[si].1.extend([lo, hi]);
                                }
                            }
                        }
                    }
                }
            }
            if budget >= self.probe_budget {
                self.slab_blockers(k, cells, skip, &mut found);
            }
        }
        found
    }

    /// The slab search for blockers of the cells `found` lacks, against region `k`: for
    /// each axis, boxes as wide as the body's reach allows on the two other axes and
    /// bisected along this one ([`SLAB_BUDGET`] queries per cell and axis). It finds
    /// sheets the cube-shrinking search misses (a horizontal sheet 1 mm thick needs a
    /// box 1 mm high but wide), and at the bottom of the bisection it asks the plane
    /// at the simplest number of the last interval ([`simplest_in`]): a forbidden line
    /// such as `x == 0.5`, or points where the predicate raises such as `x == 0`, is
    /// Forbidden only on a box of zero width.
    fn slab_blockers(
        &mut self,
        k: usize,
        cells: &[Rect],
        skip: &[Vec<bool>],
        found: &mut [Option<Blocker>],
    ) {
        let r = self.body.radius() - SLACK;
        let h = self.planning_height;
        let sphere = matches!(self.body, Body::Sphere { .. });
        let (z0, z1) = self.blocker_band(r);
        // The box for cell `c` whose range on `axis` is `lo..hi`: on the horizontal
        // axes left free, the points within `rho` of the far corners, where `rho` is
        // what the body's reach leaves at that height.
        let slab = |c: &Rect, axis: usize, lo: f64, hi: f64| -> Option<Aabb> {
            let (zl, zh) = if axis == 2 { (lo, hi) } else { (z0, z1) };
            let dz = if sphere {
                (zl - h).max(h - zh).max(0.0)
            } else {
                0.0
            };
            let rho = (r * r - dz * dz).max(0.0).sqrt() * (1.0 - 1e-9);
            let (mut x0, mut x1, mut y0, mut y1) = (c.x1 - rho, c.x0 + rho, c.y1 - rho, c.y0 + rho);
            if axis == 0 {
                (x0, x1) = (lo, hi);
            }
            if axis == 1 {
                (y0, y1) = (lo, hi);
            }
            (x0 <= x1 && y0 <= y1).then(|| Aabb {
                min: Point::new(x0, y0, zl),
                max: Point::new(x1, y1, zh),
            })
        };
        // (cell, axis, stack of (lo, hi, plane), queries)
        type Search = (usize, usize, Vec<(f64, f64, bool)>, usize);
        let mut searches: Vec<Search> = Vec::new();
        for (i, c) in cells.iter().enumerate() {
            if found[i].is_some() || skip[i].get(k) == Some(&true) {
                continue;
            }
            let (x0, x1, y0, y1) = (c.x1 - r, c.x0 + r, c.y1 - r, c.y0 + r);
            if x0 > x1 || y0 > y1 {
                continue;
            }
            // The plane at the simplest number first (a line `x == 3` is found at once),
            // then the bisection.
            for (axis, lo, hi) in [(0, x0, x1), (1, y0, y1), (2, z0, z1)] {
                let v = simplest_in(lo, hi);
                searches.push((i, axis, vec![(lo, hi, false), (v, v, true)], 0));
            }
        }
        loop {
            let mut batch = Vec::new();
            let mut owners = Vec::new();
            for (si, (i, axis, stack, asked)) in searches.iter_mut().enumerate() {
                if found[*i].is_some() || *asked >= SLAB_BUDGET {
                    continue;
                }
                while let Some((lo, hi, plane)) = stack.pop() {
                    let Some(b) = slab(&cells[*i], *axis, lo, hi) else {
                        continue;
                    };
                    if self.reach(&cells[*i], &b) < r {
                        batch.push(b);
                        owners.push((si, lo, hi, plane));
                        *asked += 1;
                        break;
                    }
                }
            }
            if batch.is_empty() {
                break;
            }
            self.box_queries += batch.len();
            let verdicts = self.regions[k].classify_boxes(&batch);
            for ((b, (si, lo, hi, plane)), v) in batch.into_iter().zip(owners).zip(verdicts) {
                let i = searches[si].0;
                match v {
                    BoxVerdict::Forbidden if found[i].is_none() => {
                        found[i] = Some(Blocker::Region {
                            name: self.regions[k].name().to_string(),
                            forbidden: b,
                        });
                    }
                    BoxVerdict::Unknown if !plane => {
                        let mid = 0.5 * (lo + hi);
                        let stack = &mut searches[si].2;
                        if (hi - lo) / 2.0 >= self.probe_min {
                            stack.extend([(mid, hi, false), (lo, mid, false)]);
                        } else {
                            let v = simplest_in(lo, hi);
                            stack.push((v, v, true));
                        }
                    }
                    _ => {}
                }
            }
        }
    }

    /// The heights a blocking box may span for a body of reach `r`: the sphere's
    /// `h +- r`, the cylinder's band.
    fn blocker_band(&self, r: f64) -> (f64, f64) {
        match self.body {
            Body::Sphere { .. } => (self.planning_height - r, self.planning_height + r),
            Body::Cylinder { z_min, z_max, .. } => (z_min, z_max),
        }
    }

    /// Does labelling give cells the full blocker search (the quick one is as long)?
    pub fn searches_fully(&self) -> bool {
        self.search_blockers && self.quick_budget >= self.probe_budget
    }

    /// The full search ([`Labeller::probe_budget`] queries per region) for blockers of
    /// cells that the quick search at labelling left MIXED, skipping for cell `i` the
    /// regions set in `masks[i]` (they allow its whole neighbourhood).
    pub fn deep_blockers(&mut self, cells: &[Rect], masks: &[u64]) -> Vec<Option<Blocker>> {
        let n = self.regions.len();
        let skip: Vec<Vec<bool>> = masks
            .iter()
            .map(|m| (0..n).map(|k| k < 64 && m & (1 << k) != 0).collect())
            .collect();
        self.region_blockers(cells, &skip, self.probe_budget)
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

    /// The box a region must allow for `c` to be free of it: `c` grown by `R` (and
    /// [`SLACK`]) horizontally, over the body's band.
    pub fn neighbourhood(&self, c: &Rect) -> Aabb {
        let (z0, z1) = self.band();
        c.to_box(self.body.radius() + SLACK, z0, z1)
    }

    /// Which regions allow the whole neighbourhood of each cell, as bit masks (bit `k`
    /// for region `k < 64`), one batched box query per region.
    pub fn allowed_masks(&mut self, cells: &[Rect]) -> Vec<u64> {
        let boxes: Vec<Aabb> = cells.iter().map(|c| self.neighbourhood(c)).collect();
        let mut masks = vec![0u64; cells.len()];
        for (k, reg) in self.regions.iter_mut().enumerate().take(64) {
            self.box_queries += boxes.len();
            for (m, v) in masks.iter_mut().zip(reg.classify_boxes(&boxes)) {
                if v == BoxVerdict::Allowed {
                    *m |= 1 << k;
                }
            }
        }
        masks
    }

    /// Labels a batch of cells (one box query per region per cell for freedom, then a
    /// search for a blocker in the cells that are not free). `inherited[i]` marks
    /// regions already known to allow a box holding cell `i`'s neighbourhood (a parent
    /// cell's, or a block's): they are not asked again, since a region that allows a
    /// box allows every box inside it. Returns each cell's label, blocker and mask.
    pub fn label(
        &mut self,
        cells: &[Rect],
        inherited: &[u64],
    ) -> Vec<(CellLabel, Option<Blocker>, u64)> {
        let n_regions = self.regions.len();
        let mut free: Vec<bool> = cells.iter().map(|c| self.shapes_clear(c)).collect();
        // A cell a static shape blocks is blocked whatever the regions say: not asked.
        let shape_blocked: Vec<Option<Blocker>> = cells
            .iter()
            .zip(&free)
            .map(|(c, &clear)| if clear { None } else { self.shape_blocker(c) })
            .collect();
        // allowed[i][k]: region k allows the whole neighbourhood of cell i (known for
        // k < 64 from `inherited`, else asked now, unless a shape blocks the cell).
        let mut allowed: Vec<Vec<bool>> = (0..cells.len())
            .map(|i| {
                let m = inherited.get(i).copied().unwrap_or(0);
                (0..n_regions)
                    .map(|k| k < 64 && m & (1 << k) != 0)
                    .collect()
            })
            .collect();
        let around: Vec<Aabb> = cells.iter().map(|c| self.neighbourhood(c)).collect();
        for (k, reg) in self.regions.iter_mut().enumerate() {
            let ask: Vec<usize> = (0..cells.len())
                .filter(|&i| !allowed[i][k] && shape_blocked[i].is_none())
                .collect();
            if ask.is_empty() {
                continue;
            }
            let boxes: Vec<Aabb> = ask.iter().map(|&i| around[i]).collect();
            self.box_queries += boxes.len();
            for (&i, v) in ask.iter().zip(reg.classify_boxes(&boxes)) {
                allowed[i][k] = v == BoxVerdict::Allowed;
            }
        }
        // A cell is free of a region that did not allow its grown square only when the
        // rounded rectangle of its reach is allowed. Cells much larger than the body are
        // split before a cover would pay off; and once a path is found (no blocker
        // searches) cells only shorten it: those are not free.
        let r = self.body.radius() + SLACK;
        let band = self.band();
        let cover = self.search_blockers;
        for (k, reg) in self.regions.iter_mut().enumerate() {
            let mut ask = Vec::new();
            for i in 0..cells.len() {
                if !free[i] || allowed[i][k] {
                    continue;
                }
                if cover && cells[i].size() <= 0.5 * r {
                    ask.push(i);
                } else {
                    free[i] = false;
                }
            }
            if ask.is_empty() {
                continue;
            }
            let ask_cells: Vec<Rect> = ask.iter().map(|&i| cells[i]).collect();
            let passed = rounded_allowed(&mut **reg, &ask_cells, r, band, &mut self.box_queries);
            for (&i, p) in ask.iter().zip(passed) {
                free[i] &= p;
            }
        }
        let masks: Vec<u64> = allowed
            .iter()
            .map(|a| {
                a.iter()
                    .take(64)
                    .enumerate()
                    .fold(0u64, |m, (k, &x)| m | (u64::from(x) << k))
            })
            .collect();
        // Blockers: static shapes first (exact, cheap), then one batched search.
        let mut out: Vec<(CellLabel, Option<Blocker>)> = free
            .iter()
            .zip(shape_blocked)
            .map(|(&f, sb)| match (f, sb) {
                (true, _) => (CellLabel::Free, None),
                (false, Some(b)) => (CellLabel::Blocked, Some(b)),
                (false, None) => (CellLabel::Mixed, None),
            })
            .collect();
        let open: Vec<usize> = (0..cells.len())
            .filter(|&i| self.search_blockers && out[i].0 == CellLabel::Mixed)
            .collect();
        let open_cells: Vec<Rect> = open.iter().map(|&i| cells[i]).collect();
        let open_skip: Vec<Vec<bool>> = open.iter().map(|&i| allowed[i].clone()).collect();
        let quick = self.quick_budget;
        for (i, b) in open
            .into_iter()
            .zip(self.region_blockers(&open_cells, &open_skip, quick))
        {
            if let Some(b) = b {
                out[i] = (CellLabel::Blocked, Some(b));
            }
        }
        out.into_iter()
            .zip(masks)
            .map(|((l, b), m)| (l, b, m))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::region::FnBoxRegion;
    use rand::{Rng, SeedableRng};

    /// A forbidden disk of radius `rho` round `c` (all heights), with its exact box test.
    fn disk(c: (f64, f64), rho: f64) -> impl Region {
        FnBoxRegion {
            name: "disk".into(),
            bbox: None,
            f: move |p: &Point| dist(p.x - c.0, p.y - c.1) <= rho,
            g: move |q: &Aabb| {
                let s = Rect::footprint(q);
                let far = s
                    .corners()
                    .iter()
                    .map(|&(x, y)| dist(x - c.0, y - c.1))
                    .fold(0.0, f64::max);
                if s.distance(c.0, c.1) > rho {
                    BoxVerdict::Allowed
                } else if far <= rho {
                    BoxVerdict::Forbidden
                } else {
                    BoxVerdict::Unknown
                }
            },
        }
    }

    /// The rounded cover never passes a cell with a forbidden point within `r` (the
    /// distance from the cell to the disk, solved by hand: distance from the cell to
    /// the centre minus the disk's radius), and passes every cell whose clearance is at
    /// least 2 % of `r` more than needed, including those the grown square refuses.
    #[test]
    fn the_rounded_cover_is_sound_and_hugs_the_disk() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let r = 0.2;
        let (mut passed_beyond_square, mut cases) = (0, 0);
        for _ in 0..4000 {
            let s = 10f64.powf(rng.random_range(-3.0..-0.5));
            let (x0, y0) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let cell = Rect {
                x0,
                x1: x0 + s,
                y0,
                y1: y0 + s,
            };
            let c = (rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5));
            let rho = rng.random_range(0.01..0.3);
            let clearance = cell.distance(c.0, c.1) - rho;
            let mut region = disk(c, rho);
            let mut q = 0;
            let ok = rounded_allowed(&mut region, &[cell], r, (-1.0, 1.0), &mut q)[0];
            assert!(q <= rounded_budget(&cell, r));
            if ok {
                assert!(clearance > r, "passed at clearance {clearance}");
            }
            if clearance > r * 1.02 {
                assert!(
                    ok,
                    "refused at clearance {clearance}, cell {cell:?}, disk {c:?} {rho}"
                );
                cases += 1;
                let square = cell.to_box(r, -1.0, 1.0);
                if region.classify_boxes(&[square])[0] != BoxVerdict::Allowed {
                    passed_beyond_square += 1;
                }
            }
        }
        // The square refuses many of them: the cover is what passes them.
        assert!(
            cases > 1000 && passed_beyond_square > 20,
            "{cases} {passed_beyond_square}"
        );
    }
}
