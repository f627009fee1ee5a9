//! Collision geometry with exact distances, so that static obstacles need no sampling.

use std::sync::Arc;

use serde::{Serialize, Serializer};

use crate::geometry::{Aabb, Point, Pose, Vector};
use crate::trimesh::TriangleMesh;

/// A collision shape in world coordinates.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Shape {
    /// A box of `size` centred at `pose`.
    Box {
        /// Centre and orientation.
        pose: Pose,
        /// Full edge lengths along the local axes.
        size: Vector,
    },
    /// A cylinder along its local z axis, centred at `pose`.
    Cylinder {
        /// Centre and orientation (the axis is the local z).
        pose: Pose,
        /// Radius of the disc.
        radius: f64,
        /// Length along the axis.
        length: f64,
    },
    /// A ball.
    Sphere {
        /// Centre.
        center: Point,
        /// Radius.
        radius: f64,
    },
    /// A triangle mesh in world coordinates, with exact distances (see
    /// [`TriangleMesh`]); serialized as its box and triangle count.
    Mesh {
        /// World bounding box, for display and extents.
        aabb: Aabb,
        /// The triangles, shared between copies of the world.
        #[serde(rename = "triangles", serialize_with = "triangle_count")]
        mesh: Arc<TriangleMesh>,
    },
}

fn triangle_count<S: Serializer>(m: &Arc<TriangleMesh>, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_u64(m.triangle_count() as u64)
}

impl Shape {
    /// A mesh from world-frame triangles (errors name the problem; see [`TriangleMesh::new`]).
    pub fn mesh(vertices: Vec<Point>, triangles: Vec<[u32; 3]>) -> Result<Shape, String> {
        let mesh = TriangleMesh::new(vertices, triangles)?;
        Ok(Shape::Mesh {
            aabb: mesh.aabb(),
            mesh: Arc::new(mesh),
        })
    }

    /// The geometry name as SDF spells it: `box`, `cylinder`, `sphere`, `mesh`.
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Box { .. } => "box",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Sphere { .. } => "sphere",
            Shape::Mesh { .. } => "mesh",
        }
    }

    /// Triangles of a mesh; `None` for the exact primitives.
    pub fn triangle_count(&self) -> Option<usize> {
        match self {
            Shape::Mesh { mesh, .. } => Some(mesh.triangle_count()),
            _ => None,
        }
    }

    /// A mesh replaced by its bounding box (how meshes were modelled before triangles:
    /// kept for comparisons); other shapes unchanged.
    pub fn as_bounding_box(&self) -> Shape {
        match self {
            Shape::Mesh { aabb, .. } => Shape::Box {
                pose: Pose::translation(aabb.center().x, aabb.center().y, aabb.center().z),
                size: aabb.size(),
            },
            other => other.clone(),
        }
    }

    /// World bounding box (exact for every kind but a rotated box's corners).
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
            Shape::Mesh { aabb, .. } => *aabb,
        }
    }

    /// Euclidean distance from `p` to the solid (0 inside; for meshes, inside a closed
    /// component, see [`TriangleMesh::distance`]).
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
            Shape::Mesh { mesh, .. } => mesh.distance(p),
        }
    }

    /// [`Shape::distance`] when it is below `cap`, else `cap` (a mesh's search stops at
    /// `cap`; the other shapes cost the same either way).
    pub fn distance_capped(&self, p: &Point, cap: f64) -> f64 {
        match self {
            Shape::Mesh { mesh, .. } => mesh.distance_capped(p, cap),
            _ => self.distance(p).min(cap),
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

    #[test]
    fn a_capped_distance_is_exact_below_the_cap() {
        let (v, t) = crate::trimesh::box_triangles(&Vector::new(2.0, 1.0, 0.5));
        let m = Shape::mesh(v, t).unwrap();
        for k in 0..400 {
            let p = Point::new(
                (k % 20) as f64 * 0.31 - 3.0,
                (k / 20) as f64 * 0.27 - 2.5,
                0.1,
            );
            let d = m.distance(&p);
            for cap in [0.05, 0.5, 1.0, 10.0] {
                let c = m.distance_capped(&p, cap);
                if d < cap {
                    assert!((c - d).abs() < 1e-12, "{p:?} {cap}: {c} vs {d}");
                } else {
                    assert_eq!(c, cap, "{p:?} {cap}: {c} vs {d}");
                }
            }
        }
    }
}
