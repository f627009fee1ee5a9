//! Stage 2: point clouds of the constraint regions, K random points (the paper's rule)
//! or a lattice, inside the part of each box that can reach the robot.

use serde::Serialize;
use stpr_planner::geometry::{Aabb, Point};
use stpr_planner::sampling::{rejection_sample, LatticeSampler, RegionSample};

use super::regions::SandboxRegion;
use super::PlanOptions;
use crate::defaults;

/// What sampling produced for one region.
#[derive(Clone, Debug, Serialize)]
pub struct CloudReport {
    /// The constraint's object.
    pub object: String,
    /// Points in the cloud (refinement included).
    pub points: usize,
    /// Points tried by the sampler.
    pub tried: usize,
    /// The sampler's try budget ran out before K points were kept.
    pub budget_exhausted: bool,
    /// Counterexamples the certificate added.
    pub added_by_refinement: usize,
}

/// The part of `b` that can matter: inside the world grown by `reach` and inside
/// the heights `(zlo, zhi)` where the body can be blocked. `None` when nothing is left.
pub fn reachable_part(b: &Aabb, world: &Aabb, reach: f64, (zlo, zhi): (f64, f64)) -> Option<Aabb> {
    let clipped = [
        b.min.x.max(world.min.x - reach),
        b.max.x.min(world.max.x + reach),
        b.min.y.max(world.min.y - reach),
        b.max.y.min(world.max.y + reach),
        b.min.z.max(zlo),
        b.max.z.min(zhi),
    ];
    // Checked before making a box: `Aabb` would swap an empty interval's ends.
    (0..3)
        .all(|a| clipped[2 * a] <= clipped[2 * a + 1])
        .then(|| Aabb::from_bounds(clipped))
}

/// One cloud per region, in region order, with its report.
pub fn sample_clouds(
    regions: &mut [SandboxRegion],
    world: &Aabb,
    reach: f64,
    z_band: (f64, f64),
    opts: &PlanOptions,
) -> (Vec<Vec<Point>>, Vec<CloudReport>) {
    let mut clouds = Vec::with_capacity(regions.len());
    let mut reports = Vec::with_capacity(regions.len());
    for (i, reg) in regions.iter_mut().enumerate() {
        let sample = match reachable_part(&reg.bbox, world, reach, z_band) {
            None => RegionSample {
                points: vec![],
                tried: 0,
                budget_exhausted: false,
            },
            Some(part) => match opts.lattice {
                Some(spacing) => {
                    let l = LatticeSampler { spacing };
                    RegionSample {
                        tried: l.nodes(&part).len(),
                        points: l.sample(reg, &part),
                        budget_exhausted: false,
                    }
                }
                None => rejection_sample(
                    reg,
                    &part,
                    opts.k,
                    defaults::TRIES_PER_POINT * opts.k.max(1),
                    opts.seed.wrapping_add(i as u64),
                ),
            },
        };
        reports.push(CloudReport {
            object: reg.name.clone(),
            points: sample.points.len(),
            tried: sample.tried,
            budget_exhausted: sample.budget_exhausted,
            added_by_refinement: 0,
        });
        clouds.push(sample.points);
    }
    (clouds, reports)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reachable_part_is_clipped_to_the_band_and_the_world() {
        let world = Aabb::from_bounds([-5.0, 5.0, -5.0, 5.0, 0.0, 2.5]);
        let b = Aabb::from_bounds([-100.0, 1.0, 0.0, 1.0, 0.0, 3.0]);
        let p = reachable_part(&b, &world, 0.25, (-0.15, 0.35)).unwrap();
        assert_eq!(p.bounds(), [-5.25, 1.0, 0.0, 1.0, 0.0, 0.35]);
        // A region entirely above the robot's reach matters nowhere.
        let high = Aabb::from_bounds([0.0, 1.0, 0.0, 1.0, 1.0, 2.0]);
        assert!(reachable_part(&high, &world, 0.25, (-0.15, 0.35)).is_none());
    }
}
