//! Points, poses and axis-aligned boxes (nalgebra underneath).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A point in world coordinates, metres.
pub type Point = Point3<f64>;
/// A displacement or size, metres.
pub type Vector = Vector3<f64>;
/// A rigid transform: full 3D rotation plus translation.
pub type Pose = Isometry3<f64>;

/// An SDF `<pose>`: `x y z roll pitch yaw`, rotation applied roll (about x), then pitch
/// (about y), then yaw (about z), all about the parent's fixed axes.
pub fn pose_xyz_rpy(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Pose {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// An axis-aligned box. `min <= max` on every axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Lowest corner.
    pub min: Point,
    /// Highest corner.
    pub max: Point,
}

impl Aabb {
    /// The box spanned by two corners, in any order.
    pub fn new(min: Point, max: Point) -> Aabb {
        Aabb {
            min: Point::new(min.x.min(max.x), min.y.min(max.y), min.z.min(max.z)),
            max: Point::new(min.x.max(max.x), min.y.max(max.y), min.z.max(max.z)),
        }
    }

    /// `[xmin, xmax, ymin, ymax, zmin, zmax]`, the predicates' bounding-box order.
    pub fn from_bounds(b: [f64; 6]) -> Aabb {
        Aabb::new(Point::new(b[0], b[2], b[4]), Point::new(b[1], b[3], b[5]))
    }

    /// The box as `[xmin, xmax, ymin, ymax, zmin, zmax]`.
    pub fn bounds(&self) -> [f64; 6] {
        [
            self.min.x, self.max.x, self.min.y, self.max.y, self.min.z, self.max.z,
        ]
    }

    /// The smallest box holding every point; `None` for no points.
    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a Point>) -> Option<Aabb> {
        let mut it = points.into_iter();
        let first = *it.next()?;
        let (mut lo, mut hi) = (first, first);
        for p in it {
            lo = Point::new(lo.x.min(p.x), lo.y.min(p.y), lo.z.min(p.z));
            hi = Point::new(hi.x.max(p.x), hi.y.max(p.y), hi.z.max(p.z));
        }
        Some(Aabb { min: lo, max: hi })
    }

    /// The smallest box holding both.
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: Point::new(
                self.min.x.min(o.min.x),
                self.min.y.min(o.min.y),
                self.min.z.min(o.min.z),
            ),
            max: Point::new(
                self.max.x.max(o.max.x),
                self.max.y.max(o.max.y),
                self.max.z.max(o.max.z),
            ),
        }
    }

    /// Is `p` in the box (faces included)?
    pub fn contains(&self, p: &Point) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// Edge lengths.
    pub fn size(&self) -> Vector {
        self.max - self.min
    }

    /// The middle point.
    pub fn center(&self) -> Point {
        nalgebra::center(&self.min, &self.max)
    }

    /// Volume, cubic metres.
    pub fn volume(&self) -> f64 {
        let s = self.size();
        s.x * s.y * s.z
    }

    /// Euclidean distance from `p` to the box (0 inside).
    pub fn distance(&self, p: &Point) -> f64 {
        let d = Vector::new(
            (self.min.x - p.x).max(p.x - self.max.x).max(0.0),
            (self.min.y - p.y).max(p.y - self.max.y).max(0.0),
            (self.min.z - p.z).max(p.z - self.max.z).max(0.0),
        );
        d.norm()
    }

    /// The box grown by `r` on every side.
    pub fn inflate(&self, r: f64) -> Aabb {
        let v = Vector::repeat(r);
        Aabb {
            min: self.min - v,
            max: self.max + v,
        }
    }

    /// Does the box reach into the heights `zmin..=zmax`?
    pub fn overlaps_z(&self, zmin: f64, zmax: f64) -> bool {
        self.max.z >= zmin && self.min.z <= zmax
    }

    /// The eight corners.
    pub fn corners(&self) -> [Point; 8] {
        let (a, b) = (self.min, self.max);
        std::array::from_fn(|i| {
            Point::new(
                if i & 1 == 0 { a.x } else { b.x },
                if i & 2 == 0 { a.y } else { b.y },
                if i & 4 == 0 { a.z } else { b.z },
            )
        })
    }

    /// The box around this box after a rigid transform (an over-approximation for
    /// rotations that are not multiples of 90 degrees).
    pub fn transformed(&self, pose: &Pose) -> Aabb {
        let pts = self.corners().map(|c| pose * c);
        Aabb::from_points(pts.iter()).unwrap()
    }
}

/// The cell of a uniform grid (cells of `side` from `origin`, `n` of them) holding
/// `v`, clamped into the grid (a NaN goes to the first cell).
pub(crate) fn grid_cell(v: f64, origin: f64, side: f64, n: usize) -> usize {
    let k = ((v - origin) / side).floor();
    if k.is_nan() || k < 0.0 {
        0
    } else {
        (k as usize).min(n - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn sdf_pose_order_is_roll_pitch_yaw_about_fixed_axes() {
        // yaw 90 degrees turns +x into +y.
        let p = pose_xyz_rpy(1.0, 2.0, 3.0, 0.0, 0.0, FRAC_PI_2);
        let q = p * Point::new(1.0, 0.0, 0.0);
        assert!((q - Point::new(1.0, 3.0, 3.0)).norm() < 1e-12);
        // roll then yaw: +y -> (roll 90) +z -> (yaw) stays +z.
        let p = pose_xyz_rpy(0.0, 0.0, 0.0, FRAC_PI_2, 0.0, FRAC_PI_2);
        let q = p * Point::new(0.0, 1.0, 0.0);
        assert!((q - Point::new(0.0, 0.0, 1.0)).norm() < 1e-12, "{q}");
        // Composition: parent * child applies the child first.
        let parent = pose_xyz_rpy(10.0, 0.0, 0.0, 0.0, 0.0, FRAC_PI_2);
        let child = pose_xyz_rpy(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let q = (parent * child) * Point::origin();
        assert!((q - Point::new(10.0, 1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn box_distance_union_and_transform() {
        let b = Aabb::from_bounds([0.0, 1.0, 0.0, 2.0, 0.0, 3.0]);
        assert_eq!(b.distance(&Point::new(0.5, 1.0, 1.0)), 0.0);
        assert!((b.distance(&Point::new(4.0, 6.0, 1.0)) - 5.0).abs() < 1e-12);
        let u = b.union(&Aabb::from_bounds([-1.0, 0.0, 5.0, 6.0, 0.0, 1.0]));
        assert_eq!(u.bounds(), [-1.0, 1.0, 0.0, 6.0, 0.0, 3.0]);
        let t = b.transformed(&pose_xyz_rpy(0.0, 0.0, 0.0, 0.0, 0.0, FRAC_PI_2));
        let e = t.bounds();
        let want = [-2.0, 0.0, 0.0, 1.0, 0.0, 3.0];
        assert!(
            e.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{e:?}"
        );
    }
}
