//! Paths inside a union of FREE cells: whether a segment lies in the union, a taut
//! path through a chain of adjacent cells, and the union as a space other planners
//! can search in ([`FreeSpace`]).

use std::collections::HashMap;

use crate::cells::{dist, Rect};
use crate::geometry::Point;

/// The union of FREE cells as a space to plan in: an edge is valid when it lies in the
/// union ([`segment_covered`]), so every state on it is proved safe.
pub struct FreeSpace {
    cells: Vec<Rect>,
    bucket: f64,
    buckets: HashMap<(i64, i64), Vec<usize>>,
}

impl FreeSpace {
    /// Indexes `cells` in square buckets of side `bucket`.
    pub fn new(cells: Vec<Rect>, bucket: f64) -> FreeSpace {
        let bucket = bucket.max(1e-6);
        let mut buckets: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (i, c) in cells.iter().enumerate() {
            let k = |v: f64| (v / bucket).floor() as i64;
            for x in k(c.x0)..=k(c.x1) {
                for y in k(c.y0)..=k(c.y1) {
                    buckets.entry((x, y)).or_default().push(i);
                }
            }
        }
        FreeSpace {
            cells,
            bucket,
            buckets,
        }
    }

    /// The cells that meet the segment's bounding box.
    fn near(&self, a: (f64, f64), b: (f64, f64)) -> Vec<Rect> {
        let k = |v: f64| (v / self.bucket).floor() as i64;
        let mut ids: Vec<usize> = Vec::new();
        for x in k(a.0.min(b.0))..=k(a.0.max(b.0)) {
            for y in k(a.1.min(b.1))..=k(a.1.max(b.1)) {
                if let Some(v) = self.buckets.get(&(x, y)) {
                    ids.extend(v);
                }
            }
        }
        ids.sort_unstable();
        ids.dedup();
        let (x0, x1, y0, y1) = (a.0.min(b.0), a.0.max(b.0), a.1.min(b.1), a.1.max(b.1));
        ids.into_iter()
            .map(|i| self.cells[i])
            .filter(|c| c.x0 <= x1 && x0 <= c.x1 && c.y0 <= y1 && y0 <= c.y1)
            .collect()
    }

    /// The cells that meet some segment of `path` (the ones its certificate needs).
    pub fn cells_along(&self, path: &[Point]) -> Vec<Rect> {
        let mut out: Vec<Rect> = Vec::new();
        for w in path.windows(2) {
            for c in self.near((w[0].x, w[0].y), (w[1].x, w[1].y)) {
                let meets = clip((w[0].x, w[0].y), (w[1].x, w[1].y), &c).is_some();
                if meets && !out.contains(&c) {
                    out.push(c);
                }
            }
        }
        out
    }
}

/// The parameter span `[t0, t1]` of the segment `a + t (b - a)`, `t` in `[0, 1]`,
/// inside the closed rectangle (Liang–Barsky), if any.
fn clip(a: (f64, f64), b: (f64, f64), c: &Rect) -> Option<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - c.x0),
        (dx, c.x1 - a.0),
        (-dy, a.1 - c.y0),
        (dy, c.y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

impl crate::rrtstar::EdgeValidity for FreeSpace {
    fn edge_valid(&self, a: &Point, b: &Point) -> bool {
        let (p, q) = ((a.x, a.y), (b.x, b.y));
        segment_covered(p, q, &self.near(p, q))
    }
}

/// Is the segment `a`–`b` inside the union of `cells`? Clips it to each (Liang–Barsky)
/// and checks the parameter intervals cover `[0, 1]` without a gap.
pub fn segment_covered(a: (f64, f64), b: (f64, f64), cells: &[Rect]) -> bool {
    covered_using(a, b, cells, &mut Vec::new())
}

/// [`segment_covered`] with a buffer for the spans (it is asked thousands of times per
/// path).
pub(super) fn covered_using(
    a: (f64, f64),
    b: (f64, f64),
    cells: &[Rect],
    spans: &mut Vec<(f64, f64)>,
) -> bool {
    spans.clear();
    spans.extend(cells.iter().filter_map(|c| clip(a, b, c)));
    spans.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    let mut reach = 0.0f64;
    let mut started = false;
    for &(t0, t1) in spans.iter() {
        if t0 > reach || (!started && t0 > 0.0) {
            return false;
        }
        started = true;
        reach = reach.max(t1);
        if reach >= 1.0 {
            return true;
        }
    }
    false
}

/// The segment two edge-adjacent rectangles share.
fn shared_edge(a: &Rect, b: &Rect) -> ((f64, f64), (f64, f64)) {
    if a.x1 == b.x0 || b.x1 == a.x0 {
        let x = if a.x1 == b.x0 { a.x1 } else { a.x0 };
        ((x, a.y0.max(b.y0)), (x, a.y1.min(b.y1)))
    } else {
        let y = if a.y1 == b.y0 { a.y1 } else { a.y0 };
        ((a.x0.max(b.x0), y), (a.x1.min(b.x1), y))
    }
}

/// The point of the axis-aligned segment `p`–`q` that minimises the distance from `a`
/// plus the distance to `b`: where the straight line from `a` to `b` (or to `b`
/// mirrored across the segment's line, when both lie on one side) crosses that line,
/// clamped to the segment (the sum is convex along it).
fn best_on_segment(a: (f64, f64), b: (f64, f64), p: (f64, f64), q: (f64, f64)) -> (f64, f64) {
    // Work in (u, v): u along the segment, v across it.
    let vertical = p.0 == q.0;
    let uv = |x: (f64, f64)| if vertical { (x.1, x.0) } else { (x.0, x.1) };
    let (pu, c) = uv(p);
    let (qu, _) = uv(q);
    let (au, av) = uv(a);
    let (bu, mut bv) = uv(b);
    if (av - c) * (bv - c) > 0.0 {
        bv = 2.0 * c - bv;
    }
    let u = if av == bv {
        0.5 * (au + bu)
    } else {
        au + (bu - au) * (c - av) / (bv - av)
    };
    let u = u.clamp(pu.min(qu), pu.max(qu));
    if vertical {
        (c, u)
    } else {
        (u, c)
    }
}

/// A path through the FREE cells `cells` (consecutive ones adjacent): start, one point
/// on each shared edge, goal. The edge points are pulled taut (each moved along its
/// edge to shorten its two segments, a few sweeps), then the path is shortened where
/// a straight segment stays in the cells' union. Consecutive points always share a
/// cell, and every returned segment was checked with [`segment_covered`].
pub(super) fn path_through(
    cells: &[Rect],
    start: (f64, f64),
    goal: (f64, f64),
) -> Option<Vec<(f64, f64)>> {
    let portals: Vec<_> = cells
        .windows(2)
        .map(|p| shared_edge(&p[0], &p[1]))
        .collect();
    let mut w = vec![start];
    for &(p, q) in &portals {
        w.push((0.5 * (p.0 + q.0), 0.5 * (p.1 + q.1)));
    }
    w.push(goal);
    for _ in 0..32 {
        let mut moved = 0.0f64;
        for k in 1..w.len() - 1 {
            let (p, q) = portals[k - 1];
            let n = best_on_segment(w[k - 1], w[k + 1], p, q);
            moved = moved.max(dist(n.0 - w[k].0, n.1 - w[k].1));
            w[k] = n;
        }
        if moved < 1e-9 {
            break;
        }
    }
    // Waypoint k lies on cell k-1's and cell k's boundary; a segment w[i]..w[j] can only
    // use cells i-1 ..= j (clamped), which keeps the check local.
    let cells_for = |i: usize, j: usize| &cells[i.saturating_sub(1)..j.min(cells.len())];
    let mut out = vec![w[0]];
    let mut spans = Vec::new();
    let mut i = 0;
    while i + 1 < w.len() {
        let mut best = i + 1;
        let far = (i + 64).min(w.len() - 1);
        for j in i + 2..=far {
            if !covered_using(w[i], w[j], cells_for(i, j), &mut spans) {
                break;
            }
            best = j;
        }
        if !covered_using(w[i], w[best], cells_for(i, best), &mut spans) {
            return None;
        }
        out.push(w[best]);
        i = best;
    }
    Some(out)
}
