//! Where a path is accepted or refused: the clearance check.
//!
//! # What is guaranteed
//! Every state the planners keep, and every point of every edge between two of them,
//! is at least the robot radius `R` from:
//! * **static shapes** (box, cylinder, sphere: exact distances; mesh: its bounding box,
//!   which contains it): states and edge samples spaced `δ` apart are checked against
//!   `R + δ/2`; distance is 1-Lipschitz, and every point of an edge is within `δ/2` of
//!   a sample, so the whole edge keeps `R`.
//! * **lattice-sampled regions** (spacing `s`): the same, with a further margin
//!   `s·√3/2`, so the robot keeps `R` from every point within `s·√3/2` of a forbidden
//!   lattice node — that is, from the whole region when every forbidden point has a
//!   forbidden lattice node that near (true for regions whose features are at least a
//!   lattice cell thick; a thinner sliver can fall between nodes).
//! * **randomly sampled regions**: only from the samples (the paper's rule). The final
//!   path certificate re-checks paths against the exact predicates.

use std::collections::HashMap;

use serde::Serialize;

use crate::geometry::{Aabb, Point};
use crate::index::ObstacleIndex;
use crate::shape::Shape;

/// How a cloud's points relate to the region they were drawn from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Coverage {
    /// Every forbidden point is assumed within `radius` of a sample (lattice clouds).
    Covered { radius: f64 },
    /// Random samples: no gap bound.
    Random,
}

pub struct Cloud {
    pub name: String,
    pub index: Box<dyn ObstacleIndex>,
    pub coverage: Coverage,
}

/// The validity checker the planners ask: is this state, this edge, far enough away?
pub struct ClearanceChecker {
    radius: f64,
    edge_step: f64,
    shapes: Vec<(String, Shape)>,
    bins: HashMap<(i64, i64), Vec<usize>>,
    bin_size: f64,
    clouds: Vec<Cloud>,
    bounds: Option<Aabb>,
}

impl ClearanceChecker {
    /// `radius` is the robot's; edges are checked every `edge_step` (at most `radius`
    /// when the radius is positive).
    pub fn new(radius: f64, edge_step: f64) -> ClearanceChecker {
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
            radius,
            edge_step,
            shapes: Vec::new(),
            bins: HashMap::new(),
            bin_size: 0.5,
            clouds: Vec::new(),
            bounds: None,
        }
    }

    pub fn radius(&self) -> f64 {
        self.radius
    }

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

    pub fn add_shape(&mut self, name: impl Into<String>, shape: Shape) {
        let i = self.shapes.len();
        // Bin by the box inflated by the check radius: a shape within reach of p is in
        // p's bin, so the state check needs only that bin.
        let b = shape.aabb().inflate(self.check_radius());
        let k = |v: f64| (v / self.bin_size).floor() as i64;
        for x in k(b.min.x)..=k(b.max.x) {
            for y in k(b.min.y)..=k(b.max.y) {
                self.bins.entry((x, y)).or_default().push(i);
            }
        }
        self.shapes.push((name.into(), shape));
    }

    pub fn add_cloud(&mut self, cloud: Cloud) {
        self.clouds.push(cloud);
    }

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
                if self.shapes[i].1.distance(p) < r {
                    return Some(&self.shapes[i].0);
                }
            }
        }
        self.clouds
            .iter()
            .find(|c| c.index.any_within(p, self.cloud_radius(c)))
            .map(|c| c.name.as_str())
    }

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
    pub fn clearance(&self, p: &Point) -> f64 {
        let shapes = self
            .shapes
            .iter()
            .map(|(_, s)| s.distance(p))
            .fold(f64::INFINITY, f64::min);
        let clouds = self
            .clouds
            .iter()
            .filter_map(|c| {
                let d = c.index.nearest_distance(p)?;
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
