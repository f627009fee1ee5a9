//! The planner's only view of forbidden space that it cannot compute itself.

use crate::geometry::{Aabb, Point};
use crate::shape::Shape;

/// A region of forbidden space: a predicate over points.
///
/// Contract: `classify` returns exactly one answer per point, in order, `true` meaning
/// forbidden. Implementations that cannot answer for a point (a predicate that raised,
/// ran out of fuel, returned a non-bool) must answer `true`: not knowing is not
/// permission. A `bounding_box`, when given, must contain every forbidden point, since
/// samplers look nowhere else. Regions are 3D: for a cylindrical body only the part in
/// its height band matters ([`crate::body::Body::z_band`]).
///
/// ```
/// use stpr_planner::geometry::{Aabb, Point};
/// use stpr_planner::region::{FnRegion, Region};
/// use stpr_planner::sampling::LatticeSampler;
///
/// let mut rug = FnRegion {
///     name: "rug".into(),
///     bbox: Some(Aabb::from_bounds([0.0, 1.0, 0.0, 1.0, 0.0, 0.1])),
///     f: |p: &Point| p.x >= 0.0 && p.x <= 1.0 && p.y >= 0.0 && p.y <= 1.0,
/// };
/// let v = rug.classify(&[Point::new(0.5, 0.5, 0.0), Point::new(2.0, 0.5, 0.0)]);
/// assert_eq!(v, vec![true, false]);
/// // Lattice sampling inside its box keeps only forbidden nodes: 10 x 10 x 1 here.
/// let b = rug.bounding_box().unwrap();
/// let pts = LatticeSampler { spacing: 0.1 }.sample(&mut rug, &b);
/// assert_eq!(pts.len(), 100);
/// ```
pub trait Region {
    /// The region's name, for reasons and reports.
    fn name(&self) -> &str;
    /// `true` = forbidden, one answer per point, in order.
    fn classify(&mut self, points: &[Point]) -> Vec<bool>;
    /// A box that contains every forbidden point, if the region knows one.
    fn bounding_box(&self) -> Option<Aabb>;
}

/// Any closure over a point is a region (handy for tests and native constraints).
pub struct FnRegion<F: FnMut(&Point) -> bool> {
    /// The region's name.
    pub name: String,
    /// A box containing every forbidden point, if known.
    pub bbox: Option<Aabb>,
    /// `true` = forbidden.
    pub f: F,
}

impl<F: FnMut(&Point) -> bool> Region for FnRegion<F> {
    fn name(&self) -> &str {
        &self.name
    }
    fn classify(&mut self, points: &[Point]) -> Vec<bool> {
        points.iter().map(&mut self.f).collect()
    }
    fn bounding_box(&self) -> Option<Aabb> {
        self.bbox
    }
}

/// A static shape seen as a region (inside = forbidden).
pub struct ShapeRegion {
    /// The region's name.
    pub name: String,
    /// The shape; its solid (distance 0) is forbidden.
    pub shape: Shape,
}

impl Region for ShapeRegion {
    fn name(&self) -> &str {
        &self.name
    }
    fn classify(&mut self, points: &[Point]) -> Vec<bool> {
        points
            .iter()
            .map(|p| self.shape.distance(p) == 0.0)
            .collect()
    }
    fn bounding_box(&self) -> Option<Aabb> {
        Some(self.shape.aabb())
    }
}
