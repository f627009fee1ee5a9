//! Proofs for a given path: the body swept along it covered by boxes every region
//! allows ([`certify_swept`], for any planner's path), or a found path's cells checked
//! again on their own ([`certify_cells`]).

use serde::Serialize;

use crate::body::Body;
use crate::cells::{dist, rounded_allowed, Rect, SLACK};
use crate::geometry::{Aabb, Point};
use crate::region::{BoxVerdict, Region};

use super::corridor::segment_covered;

/// The proof (or not) that a path is safe against the regions.
#[derive(Clone, Debug, Serialize)]
pub struct SweptCertificate {
    /// Every box covering the swept body was Allowed by every region.
    pub ok: bool,
    /// Boxes that every region allowed.
    pub allowed_boxes: usize,
    /// Boxes at the minimum size that some region did not allow (empty when `ok`).
    pub unproved: Vec<Aabb>,
    /// Box queries asked.
    pub box_queries: usize,
}

fn seg_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p.0 - (a.0 + t * dx), p.1 - (a.1 + t * dy))
}

/// Covers the body swept along each segment of `path` (x, y at `planning_height`)
/// with boxes on which every region answers Allowed, splitting boxes that are not
/// down to `min_box`. `ok` is a proof that every state on the path keeps more than
/// `R` from every forbidden point of the regions (static shapes can be passed in as
/// [`crate::region::ShapeRegion`]s).
pub fn certify_swept(
    path: &[Point],
    regions: &mut [&mut dyn Region],
    body: Body,
    planning_height: f64,
    min_box: f64,
) -> SweptCertificate {
    let r = body.radius() + SLACK;
    let (z0, z1) = body.z_band(planning_height, body.radius());
    let (z0, z1) = (z0 - SLACK, z1 + SLACK);
    let mut cert = SweptCertificate {
        ok: true,
        allowed_boxes: 0,
        unproved: Vec::new(),
        box_queries: 0,
    };
    // Pieces no longer than 2R, so their boxes hug the segment.
    let mut pieces = Vec::new();
    for w in path.windows(2) {
        let (a, b) = ((w[0].x, w[0].y), (w[1].x, w[1].y));
        let n = (((b.0 - a.0).hypot(b.1 - a.1) / (2.0 * r)).ceil() as usize).max(1);
        for k in 0..n {
            let (t0, t1) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
            let p = |t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            pieces.push((p(t0), p(t1)));
        }
    }
    if path.len() == 1 {
        let p = (path[0].x, path[0].y);
        pieces.push((p, p));
    }
    for (a, b) in pieces {
        let mut level = vec![Rect {
            x0: a.0.min(b.0) - r,
            x1: a.0.max(b.0) + r,
            y0: a.1.min(b.1) - r,
            y1: a.1.max(b.1) + r,
        }];
        while !level.is_empty() {
            let boxes: Vec<Aabb> = level.iter().map(|c| c.to_box(SLACK, z0, z1)).collect();
            let mut allowed = vec![true; level.len()];
            for reg in regions.iter_mut() {
                cert.box_queries += boxes.len();
                for (ok, v) in allowed.iter_mut().zip(reg.classify_boxes(&boxes)) {
                    *ok &= v == BoxVerdict::Allowed;
                }
            }
            let mut next = Vec::new();
            for (c, ok) in level.iter().zip(allowed) {
                if ok {
                    cert.allowed_boxes += 1;
                } else if c.size() / 2.0 >= min_box {
                    // Keep only quadrants that meet the swept disk (1-Lipschitz bound).
                    for k in c.split4() {
                        if seg_distance(k.centre(), a, b) - k.half_diag() <= r {
                            next.push(k);
                        }
                    }
                } else {
                    cert.ok = false;
                    cert.unproved.push(c.to_box(0.0, z0, z1));
                }
            }
            level = next;
        }
    }
    cert
}

/// Checks a found path's proof again, on its own: every segment lies in the union of
/// `cells` ([`segment_covered`]), and every region allows every point within `R` (plus
/// [`SLACK`]) of each cell over the body's band (the grown square Allowed, or the
/// rounded rectangle covered by Allowed boxes: [`rounded_allowed`]), so the body at
/// every state of the path keeps more than `R` from every forbidden point of the regions. (Static shapes are
/// not asked again: the cells' static clearance came from exact distances.)
pub fn certify_cells(
    path: &[Point],
    cells: &[Rect],
    regions: &mut [&mut dyn Region],
    body: Body,
    planning_height: f64,
) -> SweptCertificate {
    let r = body.radius() + SLACK;
    let (z0, z1) = body.z_band(planning_height, body.radius());
    let boxes: Vec<Aabb> = cells
        .iter()
        .map(|c| c.to_box(r, z0 - SLACK, z1 + SLACK))
        .collect();
    let covered = path
        .windows(2)
        .all(|w| segment_covered((w[0].x, w[0].y), (w[1].x, w[1].y), cells))
        && path
            .first()
            .is_some_and(|p| cells.iter().any(|c| c.contains(p.x, p.y)));
    let mut allowed = vec![true; boxes.len()];
    let mut box_queries = 0;
    for reg in regions.iter_mut() {
        box_queries += boxes.len();
        let verdicts = reg.classify_boxes(&boxes);
        // Not Allowed as a square: the rounded rectangle may still be.
        let ask: Vec<usize> = (0..cells.len())
            .filter(|&i| allowed[i] && verdicts[i] != BoxVerdict::Allowed)
            .collect();
        let ask_cells: Vec<Rect> = ask.iter().map(|&i| cells[i]).collect();
        let band = (z0 - SLACK, z1 + SLACK);
        let rounded = rounded_allowed(&mut **reg, &ask_cells, r, band, &mut box_queries);
        for (&i, ok) in ask.iter().zip(rounded) {
            allowed[i] &= ok;
        }
    }
    let unproved: Vec<Aabb> = boxes
        .iter()
        .zip(&allowed)
        .filter(|(_, a)| !**a)
        .map(|(b, _)| *b)
        .collect();
    SweptCertificate {
        ok: covered && unproved.is_empty(),
        allowed_boxes: boxes.len() - unproved.len(),
        unproved,
        box_queries,
    }
}
