//! Collision geometry with exact distances, so that static obstacles need no sampling.

use serde::Serialize;

use crate::geometry::{Aabb, Point, Pose, Vector};

/// A collision shape in world coordinates.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Shape {
    /// A box of `size` centred at `pose`.
    Box {
        pose: Pose,
        size: Vector,
    },
    /// A cylinder along its local z axis, centred at `pose`.
    Cylinder {
        pose: Pose,
        radius: f64,
        length: f64,
    },
    Sphere {
        center: Point,
        radius: f64,
    },
    /// A mesh, known by its world bounding box (which contains it, so distances to the
    /// box are never larger than to the mesh: conservative).
    Mesh {
        aabb: Aabb,
    },
}

impl Shape {
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Box { .. } => "box",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Sphere { .. } => "sphere",
            Shape::Mesh { .. } => "mesh",
        }
    }

    pub fn aabb(&self) -> Aabb {
        match self {
            Shape::Box { pose, size } => {
                Aabb::new(Point::from(-size / 2.0), Point::from(size / 2.0)).transformed(pose)
            }
            Shape::Cylinder {
                pose,
                radius,
                length,
            } => {
                // Exact for any rotation: the cylinder is the axis segment swept by a disc.
                let axis = pose.rotation * Vector::z();
                let c = pose.translation.vector;
                let half = axis * (length / 2.0);
                let ext = Vector::from_fn(|i, _| {
                    half[i].abs() + radius * (1.0 - axis[i] * axis[i]).max(0.0).sqrt()
                });
                Aabb::new(Point::from(c - ext), Point::from(c + ext))
            }
            Shape::Sphere { center, radius } => Aabb::new(
                center - Vector::repeat(*radius),
                center + Vector::repeat(*radius),
            ),
            Shape::Mesh { aabb } => *aabb,
        }
    }

    /// Euclidean distance from `p` to the solid (0 inside).
    pub fn distance(&self, p: &Point) -> f64 {
        match self {
            Shape::Box { pose, size } => {
                let q = pose.inverse_transform_point(p);
                let h = size / 2.0;
                Vector::from_fn(|i, _| (q[i].abs() - h[i]).max(0.0)).norm()
            }
            Shape::Cylinder {
                pose,
                radius,
                length,
            } => {
                let q = pose.inverse_transform_point(p);
                let radial = ((q.x * q.x + q.y * q.y).sqrt() - radius).max(0.0);
                let axial = (q.z.abs() - length / 2.0).max(0.0);
                radial.hypot(axial)
            }
            Shape::Sphere { center, radius } => ((p - center).norm() - radius).max(0.0),
            Shape::Mesh { aabb } => aabb.distance(p),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose_xyz_rpy;

    #[test]
    fn distances_to_rotated_shapes() {
        let b = Shape::Box {
            pose: pose_xyz_rpy(0.0, 0.0, 0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_4),
            size: Vector::new(2.0, 2.0, 2.0),
        };
        // The corner of the rotated square points along +x, at sqrt(2).
        assert!((b.distance(&Point::new(3.0, 0.0, 0.0)) - (3.0 - 2f64.sqrt())).abs() < 1e-12);
        assert_eq!(b.distance(&Point::new(1.3, 0.0, 0.5)), 0.0);
        let c = Shape::Cylinder {
            pose: pose_xyz_rpy(1.0, 1.0, 0.5, 0.0, 0.0, 0.0),
            radius: 0.5,
            length: 1.0,
        };
        assert!((c.distance(&Point::new(3.0, 1.0, 0.5)) - 1.5).abs() < 1e-12);
        assert!((c.distance(&Point::new(1.0, 1.0, 2.0)) - 1.0).abs() < 1e-12);
        let a = c.aabb().bounds();
        assert!(
            a.iter()
                .zip([0.5, 1.5, 0.5, 1.5, 0.0, 1.0])
                .all(|(x, y)| (x - y).abs() < 1e-12),
            "{a:?}"
        );
        // A cylinder lying along x.
        let lying = Shape::Cylinder {
            pose: pose_xyz_rpy(0.0, 0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0),
            radius: 0.5,
            length: 4.0,
        };
        let a = lying.aabb().bounds();
        assert!(
            a.iter()
                .zip([-2.0, 2.0, -0.5, 0.5, -0.5, 0.5])
                .all(|(x, y)| (x - y).abs() < 1e-9),
            "{a:?}"
        );
        let s = Shape::Sphere {
            center: Point::new(0.0, 0.0, 0.0),
            radius: 1.0,
        };
        assert!((s.distance(&Point::new(0.0, 3.0, 0.0)) - 2.0).abs() < 1e-12);
    }
}
