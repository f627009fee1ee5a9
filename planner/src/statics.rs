//! A world's static shapes as one body sees them at one planning height, prepared once
//! (the cylinder's footprints cut to its band) and indexed by position, so that a cell
//! asks only the shapes near it for their exact distances.
//!
//! The index is a uniform grid of buckets over the shapes' plane boxes. A query for
//! `(x, y)` up to `cap` visits the buckets under the square `[x - cap, x + cap] ×
//! [y - cap, y + cap]`; a shape whose plane box misses that square is farther than
//! `cap` in the plane, hence in 3D too, and the distance rules below would have
//! answered `cap` for it anyway, so leaving it out changes no answer. Each shape is
//! reported once per query: from the bucket holding the lowest corner of its box
//! clipped to the square.

use crate::body::Body;
use crate::footprint::Footprint;
use crate::geometry::{grid_cell, Aabb, Point};
use crate::shape::Shape;

/// Buckets per side at most (a world 100 m wide gets 1.6 m buckets).
const MAX_BUCKETS: usize = 64;
/// Smallest bucket side, metres: about a cell of the initial grid grown by `R`.
const MIN_BUCKET: f64 = 0.5;

/// A static shape as the body sees it, with a box to skip it by.
#[derive(Debug)]
struct Static {
    name: String,
    shape: Shape,
    /// The cylinder's view: the shape's part in the band, projected to the plane.
    footprint: Option<Footprint>,
    /// Holds everything of the shape the body can meet (plane box for the cylinder).
    reach: Option<Aabb>,
}

/// The static shapes for one body at one planning height. See the module docs.
#[derive(Debug)]
pub struct Statics {
    items: Vec<Static>,
    body: Body,
    planning_height: f64,
    /// Lowest corner of the grid and its bucket side.
    origin: [f64; 2],
    side: f64,
    nx: usize,
    ny: usize,
    /// Shapes (indices into `items`) whose plane box meets each bucket, row by row.
    buckets: Vec<Vec<u32>>,
}

impl Statics {
    /// Prepares `shapes` for `body` at `planning_height` (for the cylinder each shape is
    /// cut to the body's band here, once).
    pub fn new(shapes: &[(String, Shape)], body: Body, planning_height: f64) -> Statics {
        let items: Vec<Static> = shapes
            .iter()
            .map(|(name, shape)| {
                let (footprint, reach) = match body {
                    Body::Sphere { .. } => (None, Some(shape.aabb())),
                    Body::Cylinder { z_min, z_max, .. } => {
                        let f = Footprint::of(shape, z_min, z_max);
                        let b = f.plane_box(0.0);
                        (Some(f), b)
                    }
                };
                Static {
                    name: name.clone(),
                    shape: shape.clone(),
                    footprint,
                    reach,
                }
            })
            .collect();
        let plane = items
            .iter()
            .filter_map(|s| s.reach)
            .reduce(|a, b| a.union(&b));
        let (origin, side, nx, ny) = match plane {
            Some(b) => {
                let (w, h) = (b.max.x - b.min.x, b.max.y - b.min.y);
                let side = (w.max(h) / MAX_BUCKETS as f64).max(MIN_BUCKET);
                let n = |e: f64| ((e / side).floor() as usize + 1).min(MAX_BUCKETS + 1);
                ([b.min.x, b.min.y], side, n(w), n(h))
            }
            None => ([0.0; 2], 1.0, 0, 0),
        };
        let mut s = Statics {
            items,
            body,
            planning_height,
            origin,
            side,
            nx,
            ny,
            buckets: vec![Vec::new(); nx * ny],
        };
        for i in 0..s.items.len() {
            if let Some(b) = s.items[i].reach {
                let (i0, j0) = s.bucket(b.min.x, b.min.y);
                let (i1, j1) = s.bucket(b.max.x, b.max.y);
                for j in j0..=j1 {
                    for k in i0..=i1 {
                        s.buckets[j * nx + k].push(i as u32);
                    }
                }
            }
        }
        s
    }

    /// The body these shapes were prepared for.
    pub fn body(&self) -> Body {
        self.body
    }

    /// The planning height they were prepared at.
    pub fn planning_height(&self) -> f64 {
        self.planning_height
    }

    /// How many shapes.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// No shapes at all?
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Shape `i`'s name.
    pub fn name(&self, i: usize) -> &str {
        &self.items[i].name
    }

    /// The bucket holding `(x, y)`, clamped into the grid.
    fn bucket(&self, x: f64, y: f64) -> (usize, usize) {
        (
            grid_cell(x, self.origin[0], self.side, self.nx),
            grid_cell(y, self.origin[1], self.side, self.ny),
        )
    }

    /// Calls `visit(i)` once for each shape whose plane box meets the square of
    /// half-side `cap` around `(x, y)` (every shape that can be closer than `cap`).
    fn near(&self, x: f64, y: f64, cap: f64, mut visit: impl FnMut(usize)) {
        if self.buckets.is_empty() {
            return;
        }
        let (qx0, qy0, qx1, qy1) = (x - cap, y - cap, x + cap, y + cap);
        let (i0, j0) = self.bucket(qx0, qy0);
        let (i1, j1) = self.bucket(qx1, qy1);
        for j in j0..=j1 {
            for k in i0..=i1 {
                for &s in &self.buckets[j * self.nx + k] {
                    let Some(b) = self.items[s as usize].reach else {
                        continue;
                    };
                    if b.max.x < qx0 || b.min.x > qx1 || b.max.y < qy0 || b.min.y > qy1 {
                        continue;
                    }
                    // Once: from the bucket of the clipped box's lowest corner.
                    if self.bucket(b.min.x.max(qx0), b.min.y.max(qy0)) == (k, j) {
                        visit(s as usize);
                    }
                }
            }
        }
    }

    /// The distance the body's metric gives from the state at `(x, y)` to shape `i` (3D
    /// from the planning height for the sphere, horizontal to the band's part for the
    /// cylinder), exact below `cap`, else some value at least `cap`. Either way
    /// 1-Lipschitz in `(x, y)`, which is what the cell labels rest on.
    pub fn distance(&self, i: usize, x: f64, y: f64, cap: f64) -> f64 {
        let st = &self.items[i];
        let far = |b: &Aabb| {
            let p = match st.footprint {
                Some(_) => Point::new(x, y, 0.5 * (b.min.z + b.max.z)),
                None => Point::new(x, y, self.planning_height),
            };
            b.distance(&p) >= cap
        };
        match (&st.footprint, &st.reach) {
            (_, None) => f64::INFINITY,
            (_, Some(b)) if far(b) => cap,
            (Some(f), _) => f.distance(&Point::new(x, y, 0.0), cap),
            (None, _) => st
                .shape
                .distance_capped(&Point::new(x, y, self.planning_height), cap),
        }
    }

    /// Does every shape keep more than `need` from `(x, y)`?
    pub fn all_farther(&self, x: f64, y: f64, need: f64) -> bool {
        // Exact below the cap, at least the cap beyond it: a cap just above `need`
        // decides `> need` alike and lets the search prune everything farther.
        let cap = need.next_up();
        let mut clear = true;
        self.near(x, y, need, |i| {
            clear = clear && self.distance(i, x, y, cap) > need;
        });
        clear
    }

    /// The first shape (by index) closer than `room` to `(x, y)`, if any.
    pub fn first_closer(&self, x: f64, y: f64, room: f64) -> Option<usize> {
        let mut first: Option<usize> = None;
        self.near(x, y, room, |i| {
            if first.is_none_or(|f| i < f) && self.distance(i, x, y, room) < room {
                first = Some(i);
            }
        });
        first
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{pose_xyz_rpy, Vector};

    /// Every answer through the index equals the answer of asking every shape.
    #[test]
    fn the_index_leaves_out_only_shapes_that_are_too_far_to_matter() {
        let mut shapes = Vec::new();
        for k in 0..40 {
            let (x, y) = (
                (k * 37 % 23) as f64 * 0.7 - 3.0,
                (k * 11 % 17) as f64 * 0.6 - 2.0,
            );
            let size = Vector::new(0.1 + (k % 5) as f64 * 0.4, 0.1 + (k % 3) as f64, 1.0);
            shapes.push((
                format!("box{k}"),
                Shape::Box {
                    pose: pose_xyz_rpy(x, y, 0.5, 0.0, 0.0, (k % 4) as f64 * 0.3),
                    size,
                },
            ));
        }
        for body in [
            Body::Sphere { radius: 0.2 },
            Body::Cylinder {
                radius: 0.2,
                z_min: 0.01,
                z_max: 0.3,
            },
        ] {
            let st = Statics::new(&shapes, body, 0.1);
            let mut checked = 0;
            for a in 0..60 {
                for b in 0..60 {
                    let (x, y) = (a as f64 * 0.23 - 5.0, b as f64 * 0.19 - 4.0);
                    for need in [0.05, 0.3, 1.1, 4.0] {
                        let all = (0..st.len()).all(|i| st.distance(i, x, y, need * 2.0) > need);
                        assert_eq!(st.all_farther(x, y, need), all, "({x}, {y}) {need}");
                        let first = (0..st.len()).find(|&i| st.distance(i, x, y, need) < need);
                        assert_eq!(st.first_closer(x, y, need), first, "({x}, {y}) {need}");
                        checked += usize::from(first.is_some());
                    }
                }
            }
            assert!(checked > 1000, "too few points near a shape: {checked}");
        }
    }
}
