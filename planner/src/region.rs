//! The planner's only view of forbidden space that it cannot compute itself.

use serde::Serialize;

use crate::geometry::{Aabb, Point};
use crate::shape::Shape;

/// What a region is on every point of a box (the answer of a box query).
///
/// `Forbidden` and `Allowed` are proofs about every point of the (closed) box; a region
/// that may raise, run out of fuel or return a non-bool somewhere in the box must
/// answer `Unknown`, which is always sound.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BoxVerdict {
    /// Every point of the box is forbidden.
    Forbidden,
    /// Every point of the box is allowed.
    Allowed,
    /// Not decided (some points may be either, or the region cannot tell).
    Unknown,
}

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
    /// One [`BoxVerdict`] per box, in order. The default answers Unknown for every
    /// box, which is always sound. It does not use [`Region::bounding_box`]: for a
    /// compiled predicate that box is the predicate's own claim, which a proof must not
    /// take on trust; regions that know their geometry override this.
    fn classify_boxes(&mut self, boxes: &[Aabb]) -> Vec<BoxVerdict> {
        vec![BoxVerdict::Unknown; boxes.len()]
    }
}

/// Do two closed boxes share a point?
pub fn boxes_touch(a: &Aabb, b: &Aabb) -> bool {
    (0..3).all(|i| a.min[i] <= b.max[i] && b.min[i] <= a.max[i])
}

/// A region given by two closures: a point test and an exact (or at least sound) box
/// test. For tests and native constraints whose geometry is known.
pub struct FnBoxRegion<F: FnMut(&Point) -> bool, G: FnMut(&Aabb) -> BoxVerdict> {
    /// The region's name.
    pub name: String,
    /// A box containing every forbidden point, if known.
    pub bbox: Option<Aabb>,
    /// `true` = forbidden.
    pub f: F,
    /// The verdict on a whole box; must be sound (`Unknown` when unsure).
    pub g: G,
}

impl<F: FnMut(&Point) -> bool, G: FnMut(&Aabb) -> BoxVerdict> Region for FnBoxRegion<F, G> {
    fn name(&self) -> &str {
        &self.name
    }
    fn classify(&mut self, points: &[Point]) -> Vec<bool> {
        points.iter().map(&mut self.f).collect()
    }
    fn bounding_box(&self) -> Option<Aabb> {
        self.bbox
    }
    fn classify_boxes(&mut self, boxes: &[Aabb]) -> Vec<BoxVerdict> {
        boxes.iter().map(&mut self.g).collect()
    }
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
    fn classify_boxes(&mut self, boxes: &[Aabb]) -> Vec<BoxVerdict> {
        boxes
            .iter()
            .map(|b| shape_box_verdict(&self.shape, b))
            .collect()
    }
}

/// Margin for the rounding of [`Shape::distance`] (metres; far above its error at
/// world scales, far below any geometry that matters).
pub const SHAPE_SLACK: f64 = 1e-9;

/// A sound verdict of "inside the shape" on a box: Allowed when the shape is farther
/// than the box's half-diagonal from its centre (distance is 1-Lipschitz); Forbidden
/// when the shape is convex (box, cylinder, sphere) and holds every corner of the box
/// grown by [`SHAPE_SLACK`] (a convex set holding the corners holds the box).
pub fn shape_box_verdict(shape: &Shape, b: &Aabb) -> BoxVerdict {
    if !boxes_touch(&shape.aabb().inflate(SHAPE_SLACK), b) {
        return BoxVerdict::Allowed;
    }
    // The Lipschitz test on pieces about as long as the box's shortest side (at most
    // 8 per axis), so tall or long boxes are not judged by their long diagonal.
    let e = b.size();
    let s = e.x.min(e.y).min(e.z).max(e.max() / 8.0);
    let n: Vec<usize> = (0..3)
        .map(|i| {
            if s > 0.0 {
                ((e[i] / s).ceil() as usize).clamp(1, 8)
            } else {
                1
            }
        })
        .collect();
    let mut allowed = true;
    'outer: for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                let at = |ax: usize, t: usize| b.min[ax] + e[ax] * (t as f64 / n[ax] as f64);
                let lo = Point::new(at(0, i), at(1, j), at(2, k));
                let hi = Point::new(at(0, i + 1), at(1, j + 1), at(2, k + 1));
                let piece = Aabb { min: lo, max: hi };
                let half = (piece.size() / 2.0).norm();
                if shape.distance(&piece.center()) <= half + SHAPE_SLACK {
                    allowed = false;
                    break 'outer;
                }
            }
        }
    }
    if allowed {
        return BoxVerdict::Allowed;
    }
    let convex = !matches!(shape, Shape::Mesh { .. });
    let grown = b.inflate(SHAPE_SLACK);
    if convex && grown.corners().iter().all(|c| shape.distance(c) == 0.0) {
        return BoxVerdict::Forbidden;
    }
    BoxVerdict::Unknown
}
