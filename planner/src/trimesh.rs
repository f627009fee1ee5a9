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

use crate::geometry::{grid_cell, Aabb, Point, Vector};

/// One closed connected component: its triangles (indices into the mesh), box, and
/// the triangles binned by their extent across the inside test's ray.
#[derive(Clone)]
pub(crate) struct ClosedPart {
    pub(crate) triangles: Vec<u32>,
    pub(crate) aabb: Aabb,
    bins: RayBins,
}

/// The inside test's ray runs along +x with a slight slope (see [`RAY`]); a triangle it
/// crosses must overlap, in y and z, the strip the ray sweeps inside the part's box.
/// Triangles are binned on a grid over (y, z) by their (padded) extents, so a test asks
/// only the triangles in the bins under that strip; the others cannot be crossed, and
/// the count, hence the answer, is the same as over all of them.
#[derive(Clone)]
struct RayBins {
    origin: [f64; 2],
    side: [f64; 2],
    n: [usize; 2],
    /// Positions in `ClosedPart::triangles`, per bin (y major).
    bins: Vec<Vec<u32>>,
}

/// The inside test's ray direction: unlikely to graze an edge or a vertex of
/// axis-aligned geometry.
const RAY: [f64; 3] = [1.0, 0.000_713_7, 0.000_391_3];
/// Metres added around every extent, far above the rounding of the ray test.
const RAY_PAD: f64 = 1e-7;
/// Bins per axis at most.
const RAY_BINS: usize = 64;

impl RayBins {
    fn new(corners: &[[Point; 3]], aabb: &Aabb) -> RayBins {
        let per_axis = ((corners.len() as f64 / 2.0).sqrt().ceil() as usize).clamp(1, RAY_BINS);
        let origin = [aabb.min.y - RAY_PAD, aabb.min.z - RAY_PAD];
        let span = [
            aabb.max.y - aabb.min.y + 2.0 * RAY_PAD,
            aabb.max.z - aabb.min.z + 2.0 * RAY_PAD,
        ];
        let n = [per_axis, per_axis];
        let side = [span[0] / n[0] as f64, span[1] / n[1] as f64];
        let mut b = RayBins {
            origin,
            side,
            n,
            bins: vec![Vec::new(); n[0] * n[1]],
        };
        for (k, t) in corners.iter().enumerate() {
            let lo = |a: usize| t.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min) - RAY_PAD;
            let hi = |a: usize| t.iter().map(|p| p[a]).fold(f64::NEG_INFINITY, f64::max) + RAY_PAD;
            let (j0, j1) = b.range(0, lo(1), hi(1));
            let (i0, i1) = b.range(1, lo(2), hi(2));
            for j in j0..=j1 {
                for i in i0..=i1 {
                    b.bins[j * n[1] + i].push(k as u32);
                }
            }
        }
        b
    }

    /// The bins along axis `a` (0: y, 1: z) that `[lo, hi]` overlaps, clamped.
    fn range(&self, a: usize, lo: f64, hi: f64) -> (usize, usize) {
        let f = |v: f64| grid_cell(v, self.origin[a], self.side[a], self.n[a]);
        (f(lo), f(hi))
    }

    /// Positions of the triangles the ray from `p` can cross inside `aabb`, sorted.
    fn candidates(&self, p: &Point, aabb: &Aabb) -> Vec<u32> {
        let reach = aabb.max.x - p.x;
        if reach.is_nan() || reach < 0.0 {
            return Vec::new();
        }
        let (y0, y1) = (p.y - RAY_PAD, p.y + RAY[1] * reach + RAY_PAD);
        let (z0, z1) = (p.z - RAY_PAD, p.z + RAY[2] * reach + RAY_PAD);
        if y1 < aabb.min.y || y0 > aabb.max.y || z1 < aabb.min.z || z0 > aabb.max.z {
            return Vec::new();
        }
        let (j0, j1) = self.range(0, y0, y1);
        let (i0, i1) = self.range(1, z0, z1);
        let mut out = Vec::new();
        for j in j0..=j1 {
            for i in i0..=i1 {
                out.extend_from_slice(&self.bins[j * self.n[1] + i]);
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }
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
        // An even-odd count along the ray, over the triangles it can cross.
        let dir = Vector::new(RAY[0], RAY[1], RAY[2]);
        let hits = part
            .bins
            .candidates(p, &part.aabb)
            .into_iter()
            .filter(|&k| ray_hits(p, &dir, &self.triangle(part.triangles[k as usize] as usize)))
            .count();
        hits % 2 == 1
    }

    /// [`TriangleMesh::distance`] when it is below `cap`, else `cap`: the search of
    /// the hierarchy stops at `cap`.
    pub fn distance_capped(&self, p: &Point, cap: f64) -> f64 {
        if self.contains(p) {
            return 0.0;
        }
        match &self.surface {
            Some(s) => s
                .project_local_point_with_max_dist(p, false, cap)
                .map_or(cap, |proj| (proj.point - p).norm().min(cap)),
            None => self.distance(p).min(cap),
        }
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
    // Weld positions on a 1 µm grid: vertices sorted by grid key, one id per run of
    // equal keys (sorting beats hashing here: meshes have thousands of vertices).
    let key = |p: &Point| {
        let q = |x: f64| (x * 1e6).round() as i64;
        (q(p.x), q(p.y), q(p.z))
    };
    let keys: Vec<(i64, i64, i64)> = v.iter().map(key).collect();
    let mut order: Vec<u32> = (0..v.len() as u32).collect();
    order.sort_unstable_by_key(|&i| keys[i as usize]);
    let mut welded = vec![0u32; v.len()];
    let mut ids = 0u32;
    for (n, &i) in order.iter().enumerate() {
        if n > 0 && keys[order[n - 1] as usize] != keys[i as usize] {
            ids += 1;
        }
        welded[i as usize] = ids;
    }
    let ids = if v.is_empty() { 0 } else { ids + 1 };
    let mut parent: Vec<u32> = (0..ids).collect();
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
    let mut edges: Vec<(u32, u32)> = Vec::new();
    for (_, ts) in roots {
        // Closed when every (welded) edge is used an even number of times.
        edges.clear();
        for &ti in &ts {
            let w = tris[ti as usize].map(|k| welded[k as usize]);
            for (a, b) in [(w[0], w[1]), (w[1], w[2]), (w[2], w[0])] {
                if a != b {
                    edges.push((a.min(b), a.max(b)));
                }
            }
        }
        edges.sort_unstable();
        let even = edges.chunk_by(|a, b| a == b).all(|run| run.len() % 2 == 0);
        if !edges.is_empty() && even {
            let aabb = Aabb::from_points(
                ts.iter()
                    .flat_map(|&t| tris[t as usize].iter().map(|&k| &v[k as usize])),
            )
            .expect("a component has triangles");
            let corners: Vec<[Point; 3]> = ts
                .iter()
                .map(|&t| tris[t as usize].map(|k| v[k as usize]))
                .collect();
            let bins = RayBins::new(&corners, &aabb);
            closed.push(ClosedPart {
                triangles: ts,
                aabb,
                bins,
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

    /// The binned inside test counts the same crossings as a scan of every triangle.
    #[test]
    fn the_binned_inside_test_agrees_with_counting_every_triangle() {
        // A closed, finely tessellated ball (a UV sphere) and a closed box.
        let (mut v, mut t) = (Vec::new(), Vec::new());
        let (rings, segs) = (24usize, 48usize);
        v.push(Point::new(0.0, 0.0, 1.0));
        for i in 1..rings {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            for j in 0..segs {
                let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
                v.push(Point::new(
                    th.sin() * ph.cos(),
                    th.sin() * ph.sin(),
                    th.cos(),
                ));
            }
        }
        v.push(Point::new(0.0, 0.0, -1.0));
        let at = |i: usize, j: usize| (1 + (i - 1) * segs + j % segs) as u32;
        for j in 0..segs {
            t.push([0, at(1, j), at(1, j + 1)]);
            t.push([(v.len() - 1) as u32, at(rings - 1, j + 1), at(rings - 1, j)]);
        }
        for i in 1..rings - 1 {
            for j in 0..segs {
                t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        let ball = TriangleMesh::new(v, t).unwrap();
        let (bv, bt) = box_triangles(&Vector::new(2.0, 1.0, 0.5));
        let cube = TriangleMesh::new(bv, bt).unwrap();
        let dir = Vector::new(RAY[0], RAY[1], RAY[2]);
        let mut inside = 0;
        for m in [&ball, &cube] {
            assert_eq!(m.closed_component_count(), 1);
            let part = &m.closed_parts()[0];
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            let mut next = || rng.random_range(-1.3..1.3);
            for _ in 0..4000 {
                let p = Point::new(next(), next(), next());
                let all = part
                    .triangles
                    .iter()
                    .filter(|&&k| ray_hits(&p, &dir, &m.triangle(k as usize)))
                    .count();
                assert_eq!(m.inside_part(part, &p), all % 2 == 1, "{p:?}");
                inside += usize::from(all % 2 == 1);
            }
        }
        assert!(inside > 1000, "too few points inside: {inside}");
    }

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
