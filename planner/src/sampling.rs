//! Point clouds for obstacles and constraint regions.
//!
//! Random samples leave random gaps: the paper's failures at K=100 are paths through
//! them. [`LatticeSampler`] instead puts a point at the centre of every cell of a
//! regular lattice of spacing `s`, so every point of the sampled box lies within
//! `s * sqrt(3) / 2` of a lattice node — the margin the clearance check adds.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::geometry::{Aabb, Point};
use crate::region::Region;

/// Uniform points in a box, seeded.
pub fn uniform_in_box(b: &Aabb, k: usize, rng: &mut ChaCha8Rng) -> Vec<Point> {
    let mut c = |lo: f64, hi: f64| {
        if hi > lo {
            rng.random_range(lo..hi)
        } else {
            lo
        }
    };
    (0..k)
        .map(|_| {
            Point::new(
                c(b.min.x, b.max.x),
                c(b.min.y, b.max.y),
                c(b.min.z, b.max.z),
            )
        })
        .collect()
}

/// A seeded generator, so that runs repeat.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// What rejection sampling kept, and what it cost.
#[derive(Clone, Debug, Serialize)]
pub struct RegionSample {
    /// The forbidden points kept.
    pub points: Vec<Point>,
    /// Points tried.
    pub tried: usize,
    /// True when the try budget ran out before `k` forbidden points were found.
    pub budget_exhausted: bool,
}

/// Rejection sampling: uniform points in `bbox`, kept when the region forbids them,
/// until `k` are kept or `max_tries` have been tried.
pub fn rejection_sample(
    region: &mut dyn Region,
    bbox: &Aabb,
    k: usize,
    max_tries: usize,
    seed: u64,
) -> RegionSample {
    let mut r = rng(seed);
    let mut kept = Vec::with_capacity(k);
    let mut tried = 0;
    while kept.len() < k && tried < max_tries {
        // Batches amortise the per-call cost of a sandboxed region; their size follows
        // the acceptance rate seen so far, so little is evaluated past the k-th hit.
        let need = k - kept.len();
        let rate = if tried == 0 {
            1.0
        } else {
            (kept.len() as f64 / tried as f64).max(0.01)
        };
        let batch = ((need as f64 / rate * 1.1).ceil() as usize)
            .clamp(64, 65536)
            .min(max_tries - tried);
        let pts = uniform_in_box(bbox, batch, &mut r);
        tried += pts.len();
        for (p, f) in pts.iter().zip(region.classify(&pts)) {
            if f && kept.len() < k {
                kept.push(*p);
            }
        }
    }
    RegionSample {
        budget_exhausted: kept.len() < k,
        points: kept,
        tried,
    }
}

/// Cell centres of a regular lattice over a box.
#[derive(Clone, Copy, Debug)]
pub struct LatticeSampler {
    /// Distance between neighbouring nodes, metres.
    pub spacing: f64,
}

impl LatticeSampler {
    /// Every point of the box is within this distance of some node.
    pub fn covering_radius(&self) -> f64 {
        self.spacing * 3f64.sqrt() / 2.0
    }

    /// The cell centres of the lattice over `b` (at least one per axis).
    pub fn nodes(&self, b: &Aabb) -> Vec<Point> {
        let s = self.spacing;
        let n = |lo: f64, hi: f64| (((hi - lo) / s).ceil() as usize).max(1);
        let (nx, ny, nz) = (
            n(b.min.x, b.max.x),
            n(b.min.y, b.max.y),
            n(b.min.z, b.max.z),
        );
        let mut out = Vec::with_capacity(nx * ny * nz);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    out.push(Point::new(
                        (b.min.x + (i as f64 + 0.5) * s).min(b.max.x),
                        (b.min.y + (j as f64 + 0.5) * s).min(b.max.y),
                        (b.min.z + (k as f64 + 0.5) * s).min(b.max.z),
                    ));
                }
            }
        }
        out
    }

    /// The lattice nodes the region forbids.
    pub fn sample(&self, region: &mut dyn Region, b: &Aabb) -> Vec<Point> {
        let nodes = self.nodes(b);
        let verdicts = region.classify(&nodes);
        nodes
            .into_iter()
            .zip(verdicts)
            .filter(|(_, f)| *f)
            .map(|(p, _)| p)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::region::FnRegion;

    #[test]
    fn rejection_sampling_keeps_only_forbidden_points_and_reports_budget() {
        let mut disk = FnRegion {
            name: "disk".into(),
            bbox: None,
            f: |p: &Point| p.x * p.x + p.y * p.y < 1.0,
        };
        let b = Aabb::from_bounds([-1.0, 1.0, -1.0, 1.0, 0.0, 0.0]);
        let s = rejection_sample(&mut disk, &b, 500, 100_000, 1);
        assert_eq!(s.points.len(), 500);
        assert!(!s.budget_exhausted);
        assert!(s.points.iter().all(|p| p.x * p.x + p.y * p.y < 1.0));
        // pi/4 of the box is forbidden: about 637 tries for 500 kept.
        assert!(s.tried > 550 && s.tried < 1000, "{}", s.tried);
        let mut never = FnRegion {
            name: "never".into(),
            bbox: None,
            f: |_: &Point| false,
        };
        let s = rejection_sample(&mut never, &b, 10, 1000, 1);
        assert!(s.budget_exhausted && s.points.is_empty() && s.tried == 1000);
    }

    #[test]
    fn lattice_has_no_gap_wider_than_its_spacing() {
        let l = LatticeSampler { spacing: 0.1 };
        let b = Aabb::from_bounds([0.0, 1.0, 0.0, 0.55, 0.0, 0.2]);
        let nodes = l.nodes(&b);
        assert_eq!(nodes.len(), 10 * 6 * 2);
        let mut r = rng(3);
        for q in uniform_in_box(&b, 2000, &mut r) {
            let d = nodes
                .iter()
                .map(|n| (n - q).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(d <= l.covering_radius() + 1e-12, "gap {d} at {q}");
        }
    }
}
