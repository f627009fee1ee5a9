//! Where a path is accepted or refused: the clearance check.
//!
//! # What is guaranteed
//! Every state the planners keep, and every point of every edge between two of them,
//! keeps the robot radius `R` as its [`Body`] measures it — 3D distance for the sphere,
//! horizontal distance to whatever lies in the height band `[z_min, z_max]` for the
//! cylinder — from:
//! * **static shapes** (box, cylinder, sphere, triangle mesh: exact distances, with a
//!   closed mesh component's inside at 0; under the cylinder a tilted cylinder is a
//!   circumscribed 32-gon prism, which contains it): states and edge samples spaced `δ`
//!   apart are checked against `R + δ/2`. Both measures are distances to a fixed set
//!   (the shape, or the plane projection of its part in the band), hence 1-Lipschitz
//!   along an edge, and every point of an edge is within `δ/2` of a sample, so the
//!   whole edge keeps `R`.
//! * **lattice-sampled regions** (spacing `s`): the same, with a further margin
//!   `s·√3/2`, so the robot keeps `R` from every point within `s·√3/2` of a forbidden
//!   lattice node — that is, from the whole region when every forbidden point has a
//!   forbidden lattice node that near (true for regions whose features are at least a
//!   lattice cell thick; a thinner sliver can fall between nodes). Under the cylinder
//!   only nodes inside the band count, by horizontal distance (no larger than the 3D
//!   one, so the margin still covers): sample the region in a box clipped to
//!   [`ClearanceChecker::z_band`].
//! * **randomly sampled regions**: only from the samples (the paper's rule). The final
//!   path certificate re-checks paths against the exact predicates.

use std::collections::HashMap;

use serde::Serialize;

use crate::body::Body;
use crate::footprint::Footprint;
use crate::geometry::{Aabb, Point};
use crate::index::{default_index, ObstacleIndex};
use crate::shape::Shape;

/// How a cloud's points relate to the region they were drawn from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Coverage {
    /// Every forbidden point is assumed within `radius` of a sample (lattice clouds).
    Covered {
        /// The covering radius (for a lattice, `spacing·√3/2`).
        radius: f64,
    },
    /// Random samples: no gap bound.
    Random,
}

/// Forbidden points of one region, with how completely they cover it.
pub struct Cloud {
    /// The region's name (the reason given when it blocks a state).
    pub name: String,
    /// The points.
    pub index: Box<dyn ObstacleIndex>,
    /// How the points relate to the region.
    pub coverage: Coverage,
}

/// The validity checker the planners ask: is this state, this edge, far enough away?
///
/// Contract: a state is valid when it is inside the bounds (if set) and no static shape
/// or cloud lies within the check radius `R + edge_step/2` of it (cloud margins added),
/// as the [`Body`] measures distance; an edge is valid when its samples, `edge_step`
/// apart, are. Then every point of an accepted edge keeps `R` (the module docs list
/// what that covers). [`ClearanceChecker::conflict`] names the obstacle that refuses.
///
/// ```
/// use stpr_planner::body::Body;
/// use stpr_planner::geometry::{pose_xyz_rpy, Point, Vector};
/// use stpr_planner::shape::Shape;
/// use stpr_planner::validity::ClearanceChecker;
///
/// // A table top from z = 0.6 to 0.65: above a Waffle (0.141 m tall) ...
/// let top = Shape::Box {
///     pose: pose_xyz_rpy(0.0, 0.0, 0.625, 0.0, 0.0, 0.0),
///     size: Vector::new(1.0, 1.0, 0.05),
/// };
/// let under = Point::new(0.0, 0.0, 0.1);
/// let mut waffle = ClearanceChecker::with_body(Body::waffle(), 0.05);
/// waffle.add_shape("table top", top.clone());
/// assert!(waffle.is_valid(&under));
/// // ... but within reach of the paper's sphere of 0.6 m at the same state.
/// let mut sphere = ClearanceChecker::new(0.6, 0.05);
/// sphere.add_shape("table top", top);
/// assert_eq!(sphere.conflict(&under), Some("table top"));
/// assert!(!sphere.edge_valid(&Point::new(-2.0, 0.0, 0.1), &Point::new(2.0, 0.0, 0.1)));
/// ```
pub struct ClearanceChecker {
    body: Body,
    radius: f64,
    edge_step: f64,
    shapes: Vec<(String, Shape)>,
    /// Cylinder body only: each shape's blocked set in the plane (parallel to `shapes`).
    footprints: Vec<Footprint>,
    bins: HashMap<(i64, i64), Vec<usize>>,
    bin_size: f64,
    clouds: Vec<Cloud>,
    bounds: Option<Aabb>,
}

impl ClearanceChecker {
    /// `radius` is the robot's; edges are checked every `edge_step` (at most `radius`
    /// when the radius is positive).
    pub fn new(radius: f64, edge_step: f64) -> ClearanceChecker {
        ClearanceChecker::with_body(Body::Sphere { radius }, edge_step)
    }

    /// A checker for `body` (a sphere behaves exactly as [`ClearanceChecker::new`]).
    /// Panics on a body that fails [`Body::validate`] or a non-positive `edge_step`.
    pub fn with_body(body: Body, edge_step: f64) -> ClearanceChecker {
        if let Err(e) = body.validate() {
            panic!("{e}");
        }
        let radius = body.radius();
        assert!(
            radius >= 0.0 && edge_step > 0.0,
            "radius >= 0 and edge_step > 0"
        );
        let edge_step = if radius > 0.0 {
            edge_step.min(radius)
        } else {
            edge_step
        };
        ClearanceChecker {
            body,
            radius,
            edge_step,
            shapes: Vec::new(),
            footprints: Vec::new(),
            bins: HashMap::new(),
            bin_size: 0.5,
            clouds: Vec::new(),
            bounds: None,
        }
    }

    /// The body states are checked for.
    pub fn body(&self) -> Body {
        self.body
    }

    /// The heights where a constraint region can block a state at `planning_height`
    /// ([`Body::z_band`] with this checker's largest reach: the check radius plus the
    /// widest cloud covering radius added so far). Region sampling boxes can be
    /// clipped to it.
    pub fn z_band(&self, planning_height: f64) -> (f64, f64) {
        let reach = self
            .clouds
            .iter()
            .map(|c| self.cloud_radius(c))
            .fold(self.check_radius(), f64::max);
        self.body.z_band(planning_height, reach)
    }

    /// The robot radius `R` the checker guarantees.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Spacing of the samples along an edge.
    pub fn edge_step(&self) -> f64 {
        self.edge_step
    }

    /// The radius states and edge samples are checked against.
    pub fn check_radius(&self) -> f64 {
        self.radius + self.edge_step / 2.0
    }

    /// States outside `bounds` are invalid (the map's edge is a wall).
    pub fn with_bounds(mut self, bounds: Aabb) -> Self {
        self.bounds = Some(bounds);
        self
    }

    /// Adds a static obstacle (checked exactly; see the module docs).
    pub fn add_shape(&mut self, name: impl Into<String>, shape: Shape) {
        let i = self.shapes.len();
        // Bin by the box inflated by the check radius: a shape within reach of p is in
        // p's bin, so the state check needs only that bin.
        let reach = match self.body {
            Body::Sphere { .. } => Some(shape.aabb()),
            Body::Cylinder { z_min, z_max, .. } => {
                let f = Footprint::of(&shape, z_min, z_max);
                let b = f.plane_box(0.0);
                self.footprints.push(f);
                b
            }
        };
        if let Some(b) = reach {
            let b = b.inflate(self.check_radius());
            let k = |v: f64| (v / self.bin_size).floor() as i64;
            for x in k(b.min.x)..=k(b.max.x) {
                for y in k(b.min.y)..=k(b.max.y) {
                    self.bins.entry((x, y)).or_default().push(i);
                }
            }
        }
        self.shapes.push((name.into(), shape));
    }

    /// Adds forbidden points. For a cylinder body only the points inside its height
    /// band count, by horizontal distance: the cloud is re-indexed flattened to z = 0
    /// (with [`default_index`]).
    pub fn add_cloud(&mut self, mut cloud: Cloud) {
        if let Body::Cylinder { z_min, z_max, .. } = self.body {
            let flat: Vec<Point> = cloud
                .index
                .points()
                .into_iter()
                .filter(|p| p.z >= z_min && p.z <= z_max)
                .map(|p| Point::new(p.x, p.y, 0.0))
                .collect();
            cloud.index = default_index(&flat, self.cloud_radius(&cloud));
        }
        self.clouds.push(cloud);
    }

    /// The point clouds are queried at: the state itself for the sphere, its plane
    /// position for the cylinder (clouds are flattened, see [`Self::add_cloud`]).
    fn cloud_query(&self, p: &Point) -> Point {
        match self.body {
            Body::Sphere { .. } => *p,
            Body::Cylinder { .. } => Point::new(p.x, p.y, 0.0),
        }
    }

    /// Distance from `p` to shape `i` as the body sees it, exact below `cap`.
    fn shape_distance(&self, i: usize, p: &Point, cap: f64) -> f64 {
        match self.body {
            Body::Sphere { .. } => self.shapes[i].1.distance(p),
            Body::Cylinder { .. } => self.footprints[i].distance(p, cap),
        }
    }

    /// The static obstacles, in the order added.
    pub fn shapes(&self) -> &[(String, Shape)] {
        &self.shapes
    }

    fn cloud_radius(&self, c: &Cloud) -> f64 {
        match c.coverage {
            Coverage::Covered { radius } => self.check_radius() + radius,
            Coverage::Random => self.check_radius(),
        }
    }

    /// The first obstacle too close to `p`, by name (`None` = valid).
    pub fn conflict(&self, p: &Point) -> Option<&str> {
        if let Some(b) = &self.bounds {
            if !b.contains(p) {
                return Some("the map boundary");
            }
        }
        let r = self.check_radius();
        let key = (
            (p.x / self.bin_size).floor() as i64,
            (p.y / self.bin_size).floor() as i64,
        );
        if let Some(list) = self.bins.get(&key) {
            for &i in list {
                if self.shape_distance(i, p, r) < r {
                    return Some(&self.shapes[i].0);
                }
            }
        }
        let q = self.cloud_query(p);
        self.clouds
            .iter()
            .find(|c| c.index.any_within(&q, self.cloud_radius(c)))
            .map(|c| c.name.as_str())
    }

    /// Is `p` a valid state (no obstacle within the check radius)?
    pub fn is_valid(&self, p: &Point) -> bool {
        self.conflict(p).is_none()
    }

    /// Checks the edge from `a` (already valid) to `b`, `b` included.
    pub fn edge_valid(&self, a: &Point, b: &Point) -> bool {
        self.edge_interior_valid(a, b) && self.is_valid(b)
    }

    /// Checks the samples strictly between `a` and `b` (for callers that know both ends
    /// are valid already, such as a lattice planner with a validity cache).
    pub fn edge_interior_valid(&self, a: &Point, b: &Point) -> bool {
        let len = (b - a).norm();
        let n = (len / self.edge_step).ceil().max(1.0) as usize;
        (1..n).all(|i| self.is_valid(&(a + (b - a) * (i as f64 / n as f64))))
    }

    /// Distance from `p` to the nearest obstacle, cloud margins subtracted: what the
    /// robot's centre really keeps (clouds under [`Coverage::Random`] count their samples).
    /// For a cylinder body it is the horizontal distance to what lies in its band.
    pub fn clearance(&self, p: &Point) -> f64 {
        let shapes = (0..self.shapes.len())
            .map(|i| self.shape_distance(i, p, f64::INFINITY))
            .fold(f64::INFINITY, f64::min);
        let q = self.cloud_query(p);
        let clouds = self
            .clouds
            .iter()
            .filter_map(|c| {
                let d = c.index.nearest_distance(&q)?;
                Some(match c.coverage {
                    Coverage::Covered { radius } => d - radius,
                    Coverage::Random => d,
                })
            })
            .fold(f64::INFINITY, f64::min);
        shapes.min(clouds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{pose_xyz_rpy, Vector};
    use crate::index::GridIndex;
    use crate::region::FnRegion;
    use crate::sampling::LatticeSampler;

    fn wall() -> Shape {
        Shape::Box {
            pose: pose_xyz_rpy(0.0, 0.0, 0.5, 0.0, 0.0, 0.0),
            size: Vector::new(0.1, 4.0, 1.0),
        }
    }

    #[test]
    fn states_and_edges_keep_the_radius_from_shapes() {
        let mut c = ClearanceChecker::new(0.2, 0.05);
        c.add_shape("wall", wall());
        assert_eq!(c.conflict(&Point::new(0.2, 0.0, 0.1)), Some("wall"));
        assert!(c.is_valid(&Point::new(0.3, 0.0, 0.1)));
        // Both ends valid, the edge crosses the wall.
        assert!(!c.edge_valid(&Point::new(-1.0, 0.0, 0.1), &Point::new(1.0, 0.0, 0.1)));
        assert!(c.edge_valid(&Point::new(-1.0, 2.5, 0.1), &Point::new(1.0, 2.5, 0.1)));
        // Whatever is accepted keeps R along its whole length.
        let (a, b) = (Point::new(-1.0, 2.0, 0.1), Point::new(1.0, 2.3, 0.1));
        if c.edge_valid(&a, &b) {
            for i in 0..=1000 {
                let q = a + (b - a) * (i as f64 / 1000.0);
                assert!(
                    c.clearance(&q) >= 0.2 - 1e-9,
                    "clearance {} at {q}",
                    c.clearance(&q)
                );
            }
        }
    }

    #[test]
    fn lattice_clouds_add_their_covering_radius() {
        let l = LatticeSampler { spacing: 0.1 };
        let mut region = FnRegion {
            name: "pit".into(),
            bbox: None,
            f: |p: &Point| p.x.abs() < 0.5 && p.y.abs() < 0.5,
        };
        let pts = l.sample(
            &mut region,
            &Aabb::from_bounds([-1.0, 1.0, -1.0, 1.0, 0.0, 0.1]),
        );
        let mut c = ClearanceChecker::new(0.2, 0.05);
        c.add_cloud(Cloud {
            name: "pit".into(),
            index: Box::new(GridIndex::new(&pts, 0.3)),
            coverage: Coverage::Covered {
                radius: l.covering_radius(),
            },
        });
        // The pit's edge is at x = 0.5; a valid state keeps 0.2 from it.
        for i in 0..200 {
            let x = 0.5 + i as f64 * 0.005;
            let p = Point::new(x, 0.0, 0.05);
            if c.is_valid(&p) {
                assert!(
                    x - 0.5 >= 0.2,
                    "valid at {x}, only {} from the pit",
                    x - 0.5
                );
            }
        }
        assert!(c.is_valid(&Point::new(0.5 + 0.2 + 0.025 + 0.087 + 0.01, 0.0, 0.05)));
    }
}
