//! Stage 4: certify the returned path against the exact predicates; every forbidden
//! point the certificate finds is a real counterexample, so it joins its cloud and the
//! planner runs again, up to a budget of rounds.

use std::time::Instant;

use stpr_planner::geometry::Point;
use stpr_planner::sampled_certificate::{certify_path, Certificate};
use stpr_planner::status::PlanStatus;
use stpr_planner::world::World;

use super::regions::SandboxRegion;
use super::sample::CloudReport;
use super::search::{expansions, search, with_clouds, Problem};
use super::PlanOptions;

/// What the rounds of planning and certifying ended with.
pub struct Refined {
    /// The last planner answer.
    pub status: PlanStatus,
    /// The last path's certificate (`None` without a path).
    pub certificate: Option<Certificate>,
    /// Rounds that added counterexamples and planned again.
    pub refinements: u32,
    /// Expansions over all rounds.
    pub expansions: usize,
    /// Seconds spent planning, over all rounds.
    pub planning: f64,
    /// Seconds spent certifying, over all rounds.
    pub certification: f64,
}

/// Plans, certifies, and plans again with the counterexamples until the certificate
/// passes, there is no path, or `opts.max_refinements` rounds are spent. A vanilla
/// run (`opts.no_constraints`) certifies once and never refines: its violations are
/// the point of the baseline.
pub fn plan_and_certify(
    problem: &Problem,
    world: &World,
    regions: &mut [SandboxRegion],
    clouds: &mut [Vec<Point>],
    reports: &mut [CloudReport],
    opts: &PlanOptions,
) -> Refined {
    let names: Vec<String> = regions.iter().map(|r| r.name.clone()).collect();
    let mut out = Refined {
        status: PlanStatus::InvalidStart {
            reason: String::new(),
        },
        certificate: None,
        refinements: 0,
        expansions: 0,
        planning: 0.0,
        certification: 0.0,
    };
    loop {
        let ck = with_clouds(problem.static_checker(world), clouds, &names, opts.lattice);
        let t = Instant::now();
        let status = search(problem, &ck, opts);
        out.planning += t.elapsed().as_secs_f64();
        out.expansions += expansions(&status);
        let Some(plan) = status.plan() else {
            out.status = status;
            out.certificate = None;
            return out;
        };
        let t = Instant::now();
        let cert = certify_path(&plan.path, regions, &problem.body);
        out.certification += t.elapsed().as_secs_f64();
        if cert.ok || opts.no_constraints || out.refinements >= opts.max_refinements {
            out.status = status;
            out.certificate = Some(cert);
            return out;
        }
        out.refinements += 1;
        for v in &cert.violations {
            if let Some(i) = names.iter().position(|n| *n == v.object) {
                clouds[i].push(Point::new(v.point[0], v.point[1], v.point[2]));
                reports[i].added_by_refinement += 1;
                reports[i].points += 1;
            }
        }
    }
}
