//! What a static shape blocks for an upright cylindrical robot: the plane projection of
//! the part of the shape inside the body's height band, and the horizontal distance to
//! it (a distance to a fixed plane set, so 1-Lipschitz in the plane).
//!
//! A mesh triangle is clipped to the band and projected; the pieces are convex polygons
//! (a vertical wall gives a segment) held in a 2D bounding-volume hierarchy. A closed
//! component's inside counts too: when no surface piece covers `(x, y)`, the robot's
//! vertical axis there is wholly inside or wholly outside, and one even-odd test at the
//! band's middle height tells which. parry has no horizontal-band query, so this part
//! is ours.

use std::sync::Arc;

use crate::geometry::{Aabb, Point, Pose, Vector};
use crate::shape::Shape;
use crate::trimesh::{box_triangles, TriangleMesh};

/// Sides of the prism used for a tilted cylinder. The prism is circumscribed, so it
/// contains the cylinder (never frees a blocked state); it overshoots the radius by
/// `1/cos(π/32) - 1`, under 0.5 %.
const PRISM_SIDES: usize = 32;

/// A convex polygon in the plane, up to 5 corners (a triangle clipped by two planes).
#[derive(Clone, Copy, Debug)]
struct Poly {
    n: u8,
    v: [[f64; 2]; 5],
}

impl Poly {
    fn corners(&self) -> &[[f64; 2]] {
        &self.v[..self.n as usize]
    }

    fn bbox(&self) -> Box2 {
        let mut b = Box2::empty();
        for c in self.corners() {
            b.add(c);
        }
        b
    }

    fn distance(&self, p: [f64; 2]) -> f64 {
        let c = self.corners();
        if c.len() >= 3 {
            // Inside a convex polygon of either winding: all edge sides agree.
            let (mut pos, mut neg) = (false, false);
            for i in 0..c.len() {
                let (a, b) = (c[i], c[(i + 1) % c.len()]);
                let s = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
                pos |= s > 0.0;
                neg |= s < 0.0;
            }
            if !(pos && neg) && area2(c) > 1e-18 {
                return 0.0;
            }
        }
        let mut best = f64::INFINITY;
        for i in 0..c.len() {
            best = best.min(segment_distance(p, c[i], c[(i + 1) % c.len()]));
        }
        best
    }
}

/// `sqrt(dx² + dy²)`, as [`crate::cells::dist`]: within an ulp of `hypot` at world
/// scales and several times faster; the cells' `SLACK` covers the ulp.
#[inline]
fn plane_dist(dx: f64, dy: f64) -> f64 {
    (dx * dx + dy * dy).sqrt()
}

fn area2(c: &[[f64; 2]]) -> f64 {
    let mut a = 0.0;
    for i in 0..c.len() {
        let (p, q) = (c[i], c[(i + 1) % c.len()]);
        a += p[0] * q[1] - q[0] * p[1];
    }
    a.abs()
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    plane_dist(p[0] - a[0] - t * d[0], p[1] - a[1] - t * d[1])
}

#[derive(Clone, Copy, Debug)]
struct Box2 {
    min: [f64; 2],
    max: [f64; 2],
}

impl Box2 {
    fn empty() -> Box2 {
        Box2 {
            min: [f64::INFINITY; 2],
            max: [f64::NEG_INFINITY; 2],
        }
    }
    fn add(&mut self, c: &[f64; 2]) {
        for ((lo, hi), v) in self.min.iter_mut().zip(&mut self.max).zip(c) {
            *lo = lo.min(*v);
            *hi = hi.max(*v);
        }
    }
    fn union(&mut self, o: &Box2) {
        self.add(&o.min);
        self.add(&o.max);
    }
    fn distance(&self, p: [f64; 2]) -> f64 {
        let dx = (self.min[0] - p[0]).max(p[0] - self.max[0]).max(0.0);
        let dy = (self.min[1] - p[1]).max(p[1] - self.max[1]).max(0.0);
        plane_dist(dx, dy)
    }
    fn contains(&self, p: [f64; 2]) -> bool {
        (0..2).all(|a| p[a] >= self.min[a] && p[a] <= self.max[a])
    }
}

/// A node covers `polys[start..start + len]` (a leaf) or has children `left`, `left + 1`.
#[derive(Clone, Copy, Debug)]
struct Node {
    bbox: Box2,
    left: u32,
    start: u32,
    len: u32,
}

const LEAF: usize = 4;

/// Polygons in a bounding-volume hierarchy (median splits on the longer axis).
#[derive(Clone, Debug)]
pub(crate) struct Bvh {
    polys: Vec<Poly>,
    nodes: Vec<Node>,
}

impl Bvh {
    fn new(mut polys: Vec<Poly>) -> Bvh {
        let mut nodes = Vec::with_capacity(2 * polys.len() / LEAF + 1);
        let n = polys.len();
        nodes.push(Node {
            bbox: Box2::empty(),
            left: 0,
            start: 0,
            len: 0,
        });
        Self::build(&mut polys, &mut nodes, 0, 0, n);
        Bvh { polys, nodes }
    }

    fn build(polys: &mut [Poly], nodes: &mut Vec<Node>, at: usize, start: usize, end: usize) {
        let mut bbox = Box2::empty();
        for p in &polys[start..end] {
            bbox.union(&p.bbox());
        }
        nodes[at].bbox = bbox;
        if end - start <= LEAF {
            nodes[at].start = start as u32;
            nodes[at].len = (end - start) as u32;
            return;
        }
        let axis = if bbox.max[0] - bbox.min[0] >= bbox.max[1] - bbox.min[1] {
            0
        } else {
            1
        };
        let centre = |p: &Poly| {
            let b = p.bbox();
            b.min[axis] + b.max[axis]
        };
        let mid = (start + end) / 2;
        polys[start..end]
            .select_nth_unstable_by(mid - start, |a, b| centre(a).total_cmp(&centre(b)));
        let left = nodes.len();
        nodes[at].left = left as u32;
        for _ in 0..2 {
            nodes.push(Node {
                bbox: Box2::empty(),
                left: 0,
                start: 0,
                len: 0,
            });
        }
        Self::build(polys, nodes, left, start, mid);
        Self::build(polys, nodes, left + 1, mid, end);
    }

    /// The distance to the nearest polygon when it is below `cap`; otherwise some value
    /// at least `cap` (the search stops looking further than it has to).
    fn nearest(&self, p: [f64; 2], cap: f64) -> f64 {
        if self.polys.is_empty() {
            return f64::INFINITY;
        }
        let mut best = cap;
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i];
            if n.bbox.distance(p) >= best {
                continue;
            }
            if n.len > 0 || n.left == 0 {
                for poly in &self.polys[n.start as usize..(n.start + n.len) as usize] {
                    best = best.min(poly.distance(p));
                }
                if best == 0.0 {
                    return 0.0;
                }
            } else {
                // Nearer child last, so it is searched first.
                let (l, r) = (n.left as usize, n.left as usize + 1);
                let (dl, dr) = (
                    self.nodes[l].bbox.distance(p),
                    self.nodes[r].bbox.distance(p),
                );
                if dl < dr {
                    stack.push(r);
                    stack.push(l);
                } else {
                    stack.push(l);
                    stack.push(r);
                }
            }
        }
        best
    }

    fn bbox(&self) -> Box2 {
        self.nodes[0].bbox
    }
}

/// A shape as an upright cylinder robot sees it within its height band `[z0, z1]`.
#[derive(Clone, Debug)]
pub(crate) enum Footprint {
    /// Nothing of the shape lies in the band.
    Empty,
    Disc {
        c: [f64; 2],
        r: f64,
    },
    Polygons {
        bvh: Bvh,
        /// Closed components that reach into the band, for the inside test.
        solids: Option<Arc<TriangleMesh>>,
        z_mid: f64,
    },
}

impl Footprint {
    pub(crate) fn of(shape: &Shape, z0: f64, z1: f64) -> Footprint {
        let upright = |pose: &Pose| (pose.rotation * Vector::z()).z.abs() > 1.0 - 1e-12;
        match shape {
            Shape::Sphere { center, radius } => {
                let dz = (z0 - center.z).max(center.z - z1).max(0.0);
                if dz >= *radius {
                    Footprint::Empty
                } else {
                    Footprint::Disc {
                        c: [center.x, center.y],
                        r: (radius * radius - dz * dz).sqrt(),
                    }
                }
            }
            Shape::Cylinder {
                pose,
                radius,
                length,
            } if upright(pose) => {
                let c = pose.translation.vector;
                if c.z + length / 2.0 < z0 || c.z - length / 2.0 > z1 {
                    Footprint::Empty
                } else {
                    Footprint::Disc {
                        c: [c.x, c.y],
                        r: *radius,
                    }
                }
            }
            Shape::Cylinder {
                pose,
                radius,
                length,
            } => {
                let (v, t) = prism(*radius, *length);
                let v = v.into_iter().map(|p| pose * p).collect();
                let m = TriangleMesh::new(v, t).expect("a prism has triangles");
                Self::of_mesh(&Arc::new(m), z0, z1)
            }
            Shape::Box { pose, size } if upright(pose) => {
                let a = shape.aabb();
                if a.max.z < z0 || a.min.z > z1 {
                    return Footprint::Empty;
                }
                // The box's plane section is its rectangle whatever the band.
                let h = size / 2.0;
                let mut v = [[0.0; 2]; 5];
                for (i, (sx, sy)) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .into_iter()
                    .enumerate()
                {
                    let q = pose * Point::new(sx * h.x, sy * h.y, 0.0);
                    v[i] = [q.x, q.y];
                }
                Footprint::Polygons {
                    bvh: Bvh::new(vec![Poly { n: 4, v }]),
                    solids: None,
                    z_mid: (z0 + z1) / 2.0,
                }
            }
            Shape::Box { pose, size } => {
                let (v, t) = box_triangles(size);
                let v = v.into_iter().map(|p| pose * p).collect();
                let m = TriangleMesh::new(v, t).expect("a box has triangles");
                Self::of_mesh(&Arc::new(m), z0, z1)
            }
            Shape::Mesh { mesh, .. } => Self::of_mesh(mesh, z0, z1),
        }
    }

    fn of_mesh(mesh: &Arc<TriangleMesh>, z0: f64, z1: f64) -> Footprint {
        let mut polys = Vec::new();
        for i in 0..mesh.triangle_count() {
            if let Some(p) = clip(&mesh.triangle(i), z0, z1) {
                polys.push(p);
            }
        }
        if polys.is_empty() {
            return Footprint::Empty;
        }
        let reaches = mesh
            .closed_parts()
            .iter()
            .any(|c| c.aabb.max.z >= z0 && c.aabb.min.z <= z1);
        Footprint::Polygons {
            bvh: Bvh::new(polys),
            solids: reaches.then(|| mesh.clone()),
            z_mid: (z0 + z1) / 2.0,
        }
    }

    /// Horizontal distance from `(p.x, p.y)` to the blocked set, exact below `cap`.
    pub(crate) fn distance(&self, p: &Point, cap: f64) -> f64 {
        match self {
            Footprint::Empty => f64::INFINITY,
            Footprint::Disc { c, r } => (plane_dist(p.x - c[0], p.y - c[1]) - r).max(0.0),
            Footprint::Polygons { bvh, solids, z_mid } => {
                let q = [p.x, p.y];
                let d = bvh.nearest(q, cap);
                if d == 0.0 {
                    return 0.0;
                }
                if let Some(m) = solids {
                    let at = Point::new(p.x, p.y, *z_mid);
                    if bvh.bbox().contains(q)
                        && m.closed_parts().iter().any(|c| {
                            c.aabb.min.x <= p.x
                                && p.x <= c.aabb.max.x
                                && c.aabb.min.y <= p.y
                                && p.y <= c.aabb.max.y
                                && m.inside_part(c, &at)
                        })
                    {
                        return 0.0;
                    }
                }
                d
            }
        }
    }

    /// The plane box of the blocked set (`None` when empty).
    pub(crate) fn plane_box(&self, z: f64) -> Option<Aabb> {
        let b = match self {
            Footprint::Empty => return None,
            Footprint::Disc { c, r } => Box2 {
                min: [c[0] - r, c[1] - r],
                max: [c[0] + r, c[1] + r],
            },
            Footprint::Polygons { bvh, .. } => bvh.bbox(),
        };
        Some(Aabb::new(
            Point::new(b.min[0], b.min[1], z),
            Point::new(b.max[0], b.max[1], z),
        ))
    }
}

/// The part of a triangle with `z0 <= z <= z1`, projected to the plane.
fn clip(t: &[Point; 3], z0: f64, z1: f64) -> Option<Poly> {
    let mut poly: Vec<Point> = t.to_vec();
    for (level, keep_above) in [(z0, true), (z1, false)] {
        let inside = |p: &Point| {
            if keep_above {
                p.z >= level
            } else {
                p.z <= level
            }
        };
        let mut out = Vec::with_capacity(poly.len() + 1);
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            if inside(&a) {
                out.push(a);
            }
            if inside(&a) != inside(&b) {
                let s = (level - a.z) / (b.z - a.z);
                out.push(a + (b - a) * s);
            }
        }
        poly = out;
        if poly.is_empty() {
            return None;
        }
    }
    let mut v = [[0.0; 2]; 5];
    let n = poly.len().min(5);
    for (i, p) in poly.iter().take(n).enumerate() {
        v[i] = [p.x, p.y];
    }
    Some(Poly { n: n as u8, v })
}

/// A closed prism around a cylinder of `radius` and `length` along local z, centred.
fn prism(radius: f64, length: f64) -> (Vec<Point>, Vec<[u32; 3]>) {
    let n = PRISM_SIDES;
    let r = radius / (std::f64::consts::PI / n as f64).cos();
    let mut v = Vec::with_capacity(2 * n + 2);
    for k in 0..n {
        let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        for z in [-length / 2.0, length / 2.0] {
            v.push(Point::new(r * a.cos(), r * a.sin(), z));
        }
    }
    v.push(Point::new(0.0, 0.0, -length / 2.0));
    v.push(Point::new(0.0, 0.0, length / 2.0));
    let (lo, hi) = (2 * n as u32, 2 * n as u32 + 1);
    let mut t = Vec::with_capacity(4 * n);
    for k in 0..n as u32 {
        let j = (k + 1) % n as u32;
        let (a0, a1, b0, b1) = (2 * k, 2 * k + 1, 2 * j, 2 * j + 1);
        t.push([a0, b0, a1]);
        t.push([a1, b0, b1]);
        t.push([lo, b0, a0]);
        t.push([hi, a1, b1]);
    }
    (v, t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose_xyz_rpy;

    #[test]
    fn a_triangle_clipped_by_the_band_keeps_only_its_middle() {
        // A vertical triangle in the plane y = 0, from z = 0 to 1: within [0.25, 0.5]
        // it is a segment from x = 0 to x = 0.75 (its slanted side is x = 1 - z).
        let t = [
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 0.0, 1.0),
        ];
        let p = clip(&t, 0.25, 0.5).unwrap();
        let xs: Vec<f64> = p.corners().iter().map(|c| c[0]).collect();
        assert!((xs.iter().cloned().fold(f64::MIN, f64::max) - 0.75).abs() < 1e-12);
        assert!((p.distance([0.75, 0.3]) - 0.3).abs() < 1e-12);
        assert!((p.distance([1.0, 0.0]) - 0.25).abs() < 1e-12);
        assert!(clip(&t, 1.5, 2.0).is_none());
    }

    #[test]
    fn a_tilted_box_blocks_like_its_section() {
        // A cube of side 1 turned 45 degrees about x, centred at z = 1: its section at
        // z = 1 (band [0.95, 1.05]) spans |y| <= sqrt(2)/2 plus a little for the band.
        let s = Shape::Box {
            pose: pose_xyz_rpy(0.0, 0.0, 1.0, std::f64::consts::FRAC_PI_4, 0.0, 0.0),
            size: Vector::new(1.0, 1.0, 1.0),
        };
        let f = Footprint::of(&s, 0.95, 1.05);
        assert_eq!(f.distance(&Point::new(0.0, 0.0, 0.0), 1.0), 0.0);
        let d = f.distance(&Point::new(0.0, 1.0, 0.0), 10.0);
        assert!((d - (1.0 - 2f64.sqrt() / 2.0)).abs() < 1e-9, "{d}");
        assert!((f.distance(&Point::new(1.0, 0.0, 0.0), 10.0) - 0.5).abs() < 1e-9);
        assert!(matches!(Footprint::of(&s, 2.0, 3.0), Footprint::Empty));
    }
}
