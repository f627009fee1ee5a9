//! Triangle meshes in world coordinates, with exact 3D distances.
//!
//! Surface distances go through parry's [`TriMesh`] (a bounding-volume hierarchy, QBVH).
//! Solid semantics come from our own even-odd ray test, applied only to the connected
//! components that are closed (every edge shared by an even number of triangles): a
//! point inside a closed bed is at distance 0, not at the distance to its surface.
//! Open components (a lone wall face, a floor sheet) have no inside; only their surface
//! counts. We do not use parry's pseudo-normal `solid` projection because it needs a
//! consistently oriented manifold, which FBX-exported collision meshes do not promise;
//! the parity test needs only closedness.

use std::collections::HashMap;
use std::fmt;

use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::TriMesh;

use crate::geometry::{Aabb, Point, Vector};

/// One closed connected component: its triangles (indices into the mesh) and box.
#[derive(Clone)]
pub(crate) struct ClosedPart {
    pub(crate) triangles: Vec<u32>,
    pub(crate) aabb: Aabb,
}

/// A triangle mesh placed in the world (scale and pose applied).
#[derive(Clone)]
pub struct TriangleMesh {
    vertices: Vec<Point>,
    triangles: Vec<[u32; 3]>,
    aabb: Aabb,
    /// `None` when every triangle is degenerate (then only the vertices and edges,
    /// seen through the closed parts, are left; such a mesh has no area to hit).
    surface: Option<TriMesh>,
    closed: Vec<ClosedPart>,
    components: usize,
}

impl TriangleMesh {
    /// Builds the mesh and its queries. Fails, naming the problem, on no triangles or an
    /// index past the vertex list.
    pub fn new(vertices: Vec<Point>, triangles: Vec<[u32; 3]>) -> Result<TriangleMesh, String> {
        if triangles.is_empty() {
            return Err("the mesh has no triangles".into());
        }
        if let Some(t) = triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
        {
            return Err(format!(
                "triangle {t:?} indexes past the {} vertices",
                vertices.len()
            ));
        }
        if vertices
            .iter()
            .any(|v| !v.coords.iter().all(|c| c.is_finite()))
        {
            return Err("a vertex is not a finite number".into());
        }
        let aabb = Aabb::from_points(
            triangles
                .iter()
                .flat_map(|t| t.iter().map(|&i| &vertices[i as usize])),
        )
        .expect("at least one triangle");
        // parry's triangle projection divides by the area: leave out zero-area ones. Their
        // points lie on edges of neighbours in a closed mesh, and a stray sliver (a
        // segment) is too thin to matter at the robot's scale.
        let proper: Vec<[u32; 3]> = triangles
            .iter()
            .copied()
            .filter(|t| tri_area(&vertices, t) > 1e-14)
            .collect();
        let surface = if proper.is_empty() {
            None
        } else {
            Some(TriMesh::new(vertices.clone(), proper).map_err(|e| e.to_string())?)
        };
        let (components, closed) = components(&vertices, &triangles);
        Ok(TriangleMesh {
            vertices,
            triangles,
            aabb,
            surface,
            closed,
            components,
        })
    }

    /// The corner positions.
    pub fn vertices(&self) -> &[Point] {
        &self.vertices
    }

    /// Corner indices, three per triangle.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// The corners of triangle `i`.
    pub fn triangle(&self, i: usize) -> [Point; 3] {
        self.triangles[i].map(|k| self.vertices[k as usize])
    }

    /// Number of triangles (after fan-triangulating polygons).
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Connected components (triangles sharing a vertex position are connected).
    pub fn component_count(&self) -> usize {
        self.components
    }

    /// Components with an inside (see the module docs).
    pub fn closed_component_count(&self) -> usize {
        self.closed.len()
    }

    /// World bounding box of the triangles.
    pub fn aabb(&self) -> Aabb {
        self.aabb
    }

    pub(crate) fn closed_parts(&self) -> &[ClosedPart] {
        &self.closed
    }

    /// Is `p` strictly inside a closed component?
    pub fn contains(&self, p: &Point) -> bool {
        self.closed
            .iter()
            .any(|c| c.aabb.contains(p) && self.inside_part(c, p))
    }

    pub(crate) fn inside_part(&self, part: &ClosedPart, p: &Point) -> bool {
        // An even-odd count along a ray whose direction is unlikely to graze an edge or
        // a vertex of axis-aligned geometry.
        let dir = Vector::new(1.0, 0.000_713_7, 0.000_391_3);
        let hits = part
            .triangles
            .iter()
            .filter(|&&t| ray_hits(p, &dir, &self.triangle(t as usize)))
            .count();
        hits % 2 == 1
    }

    /// Euclidean distance from `p` to the mesh: 0 inside a closed component, else to
    /// the nearest triangle.
    pub fn distance(&self, p: &Point) -> f64 {
        if self.contains(p) {
            return 0.0;
        }
        match &self.surface {
            Some(s) => s.distance_to_local_point(p, false),
            None => self
                .vertices
                .iter()
                .map(|v| (v - p).norm())
                .fold(f64::INFINITY, f64::min),
        }
    }
}

impl PartialEq for TriangleMesh {
    fn eq(&self, o: &Self) -> bool {
        self.vertices == o.vertices && self.triangles == o.triangles
    }
}

impl fmt::Debug for TriangleMesh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TriangleMesh")
            .field("triangles", &self.triangles.len())
            .field("vertices", &self.vertices.len())
            .field("components", &self.components)
            .field("closed", &self.closed.len())
            .field("aabb", &self.aabb)
            .finish()
    }
}

fn tri_area(v: &[Point], t: &[u32; 3]) -> f64 {
    let [a, b, c] = t.map(|i| v[i as usize]);
    (b - a).cross(&(c - a)).norm() / 2.0
}

/// Möller–Trumbore: does the ray `o + s·d`, `s > 0`, cross the triangle?
fn ray_hits(o: &Point, d: &Vector, t: &[Point; 3]) -> bool {
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let p = d.cross(&e2);
    let det = e1.dot(&p);
    if det.abs() < 1e-15 {
        return false;
    }
    let inv = 1.0 / det;
    let s = o - t[0];
    let u = s.dot(&p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(&e1);
    let v = d.dot(&q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    e2.dot(&q) * inv > 0.0
}

/// Connected components by shared vertex positions (exporters duplicate vertices per
/// normal or UV, so indices alone would split a box into six faces), and which of them
/// are closed.
fn components(v: &[Point], tris: &[[u32; 3]]) -> (usize, Vec<ClosedPart>) {
    // Weld positions on a 1 µm grid.
    let mut weld: HashMap<(i64, i64, i64), u32> = HashMap::new();
    let key = |p: &Point| {
        let q = |x: f64| (x * 1e6).round() as i64;
        (q(p.x), q(p.y), q(p.z))
    };
    let welded: Vec<u32> = v
        .iter()
        .map(|p| {
            let n = weld.len() as u32;
            *weld.entry(key(p)).or_insert(n)
        })
        .collect();
    let mut parent: Vec<u32> = (0..weld.len() as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    for t in tris {
        let a = find(&mut parent, welded[t[0] as usize]);
        for &k in &t[1..] {
            let b = find(&mut parent, welded[k as usize]);
            if a != b {
                parent[b as usize] = a;
            }
        }
    }
    let mut by_root: HashMap<u32, Vec<u32>> = HashMap::new();
    for (i, t) in tris.iter().enumerate() {
        let r = find(&mut parent, welded[t[0] as usize]);
        by_root.entry(r).or_default().push(i as u32);
    }
    let count = by_root.len();
    let mut closed = Vec::new();
    let mut roots: Vec<_> = by_root.into_iter().collect();
    roots.sort_by_key(|(_, ts)| ts[0]);
    for (_, ts) in roots {
        let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
        for &ti in &ts {
            let w = tris[ti as usize].map(|k| welded[k as usize]);
            for (a, b) in [(w[0], w[1]), (w[1], w[2]), (w[2], w[0])] {
                if a != b {
                    *edges.entry((a.min(b), a.max(b))).or_default() += 1;
                }
            }
        }
        if !edges.is_empty() && edges.values().all(|&n| n % 2 == 0) {
            let aabb = Aabb::from_points(
                ts.iter()
                    .flat_map(|&t| tris[t as usize].iter().map(|&k| &v[k as usize])),
            )
            .expect("a component has triangles");
            closed.push(ClosedPart {
                triangles: ts,
                aabb,
            });
        }
    }
    (count, closed)
}

/// The 12 triangles of a box of `size` centred at the origin (outward winding).
pub fn box_triangles(size: &Vector) -> (Vec<Point>, Vec<[u32; 3]>) {
    let h = size / 2.0;
    let v: Vec<Point> = (0..8)
        .map(|i| {
            Point::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            )
        })
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    (v, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_closed_box_has_an_inside_and_an_open_one_does_not() {
        let (v, t) = box_triangles(&Vector::new(2.0, 2.0, 2.0));
        let m = TriangleMesh::new(v.clone(), t.clone()).unwrap();
        assert_eq!((m.component_count(), m.closed_component_count()), (1, 1));
        assert_eq!(m.distance(&Point::new(0.2, 0.3, -0.1)), 0.0);
        assert!((m.distance(&Point::new(3.0, 0.0, 0.0)) - 2.0).abs() < 1e-12);
        assert!((m.distance(&Point::new(2.0, 2.0, 0.0)) - 2f64.sqrt()).abs() < 1e-12);
        // Without its top (two triangles) the box is open: the centre is 1 from the rest.
        let open = TriangleMesh::new(v, t[..2].iter().chain(&t[4..]).copied().collect()).unwrap();
        assert_eq!(open.closed_component_count(), 0);
        assert!((open.distance(&Point::origin()) - 1.0).abs() < 1e-12);
        assert!(TriangleMesh::new(vec![Point::origin()], vec![[0, 0, 1]])
            .unwrap_err()
            .contains("indexes past"));
    }
}
