//! The planner's only view of forbidden space that it cannot compute itself.

use crate::geometry::{Aabb, Point};
use crate::shape::Shape;

/// A region of forbidden space: a predicate over points.
///
/// Implementations that cannot answer for a point (a predicate that raised, ran out of
/// fuel, returned a non-bool) must answer `true`: not knowing is not permission.
pub trait Region {
    fn name(&self) -> &str;
    /// `true` = forbidden, one answer per point, in order.
    fn classify(&mut self, points: &[Point]) -> Vec<bool>;
    /// A box that contains every forbidden point, if the region knows one.
    fn bounding_box(&self) -> Option<Aabb>;
}

/// Any closure over a point is a region (handy for tests and native constraints).
pub struct FnRegion<F: FnMut(&Point) -> bool> {
    pub name: String,
    pub bbox: Option<Aabb>,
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
    pub name: String,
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
