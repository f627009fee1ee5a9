//! The certified stage: instead of sampling, the compiled predicates are evaluated over
//! boxes (interval arithmetic, inside the sandbox) and the static world by its exact
//! distances, on an adaptive quadtree of cells (the planner's `certified` module).
//! `found` comes with a path through FREE cells and a swept-body certificate of kind
//! `proof`; `infeasible` with the separated component; otherwise `undecided`.

use std::time::{Duration, Instant};

use serde::Serialize;
use stpr_planner::cells::{CellLabel, Rect};
use stpr_planner::certified::{
    certify_cells, certify_swept, plan_certified, CertifiedConfig, CertifiedProblem,
    CertifiedStats, CertifiedStatus, FreeSpace, SweptCertificate,
};
use stpr_planner::geometry::Point;
use stpr_planner::region::Region;
use stpr_planner::rrtstar;
use stpr_planner::status::{Plan, PlanStatus};
use stpr_planner::world::World;

use super::regions::SandboxRegion;
use super::search::{self, Problem};
use super::{PlanOptions, PlannerKind};

/// Smallest box the swept-body certificate splits down to (metres).
const SWEPT_MIN_BOX: f64 = 1e-4;

/// What the certified planner could not decide.
#[derive(Clone, Debug, Serialize)]
pub struct Undecided {
    /// Which budget stopped it.
    pub reason: String,
    /// The MIXED cells standing in the way (on the best remaining route).
    pub mixed_cells: Vec<Rect>,
    /// The smallest cell side reached (metres).
    pub min_cell: f64,
}

/// What the certified stage ended with.
pub struct Proved {
    /// The planner's answer with its proof.
    pub status: CertifiedStatus,
    /// Cells and box queries.
    pub stats: CertifiedStats,
    /// The found path's swept-body certificate.
    pub certificate: Option<SweptCertificate>,
    /// RRT*'s path when it was the planner and found one inside the FREE cells (it then
    /// replaces the cell path and is the one certified).
    pub rrt: Option<Plan>,
    /// Why the planner's own path is not the one returned, when it is not.
    pub note: Option<String>,
    /// Every cell of the decomposition with its label.
    pub cells: Vec<(Rect, CellLabel)>,
    /// Seconds in the quadtree planner.
    pub planning: f64,
    /// Seconds in the swept-body certificate.
    pub certification: f64,
}

/// Names of the regions that cannot answer box queries (interpreted predicates), with
/// why each is not compiled.
pub fn not_compiled(regions: &[SandboxRegion]) -> Vec<String> {
    regions
        .iter()
        .filter(|r| !r.answers_boxes())
        .map(|r| match r.predicate.tier_reason() {
            Some(why) => format!("{} ({why})", r.name),
            None => r.name.clone(),
        })
        .collect()
}

/// Plans with proofs. Every region must answer box queries (see [`not_compiled`]);
/// one that does not only makes cells MIXED, so the answer stays sound.
pub fn plan_proved(
    problem: &Problem,
    world: &World,
    regions: &mut [SandboxRegion],
    opts: &PlanOptions,
) -> Proved {
    let statics = world.statics(problem.body, problem.height);
    let cfg = CertifiedConfig {
        min_cell: opts.min_cell,
        max_cells: opts.max_cells,
        time_limit: Duration::from_secs_f64(opts.time_limit),
        ..Default::default()
    };
    let t = Instant::now();
    let mut result = {
        let mut dyn_regions = if opts.no_constraints {
            Vec::new()
        } else {
            as_regions(regions)
        };
        plan_certified(
            CertifiedProblem {
                bounds: problem.bounds,
                planning_height: problem.height,
                body: problem.body,
                statics: &statics,
                regions: &mut dyn_regions,
            },
            problem.start,
            problem.goal,
            &cfg,
        )
    };
    // RRT* grows only through FREE cells, so each of its edges is proved safe. It is
    // not complete: when it misses a passage the cells proved open, the cells' own
    // path is the answer, and the report says so.
    let mut note = None;
    let rrt = match (&result.status, opts.planner) {
        (CertifiedStatus::Found { .. }, PlannerKind::Rrtstar) if !opts.no_constraints => {
            let space = FreeSpace::new(result.free_cells(), problem.radius().max(opts.min_cell));
            let (rrt_problem, rrt_cfg) = search::rrt_setup(problem, opts);
            match rrtstar::plan_in(&rrt_problem, &rrt_cfg, &space) {
                PlanStatus::Found(plan) => Some((plan, space)),
                _ => {
                    note = Some(format!(
                        "RRT* found no path through the FREE cells within {} iterations; the path is the cell decomposition's (A* on the cells)",
                        opts.rrt_iterations
                    ));
                    None
                }
            }
        }
        _ => None,
    };
    let planning = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut dyn_regions = as_regions(regions);
    let (body, h) = (problem.body, problem.height);
    let certificate =
        match (&result.status, &rrt) {
            (_, Some((plan, space))) => {
                let cells = space.cells_along(&plan.path);
                Some(certify_cells(&plan.path, &cells, &mut dyn_regions, body, h))
            }
            // The baseline's path was planned blind to the regions: cover its swept body
            // with boxes, as for any planner's path.
            (CertifiedStatus::Found { path, .. }, None) if opts.no_constraints => Some(
                certify_swept(path, &mut dyn_regions, body, h, SWEPT_MIN_BOX),
            ),
            (CertifiedStatus::Found { path, proof, .. }, None) => {
                Some(certify_cells(path, &proof.cells, &mut dyn_regions, body, h))
            }
            _ => None,
        };
    Proved {
        status: result.status,
        stats: result.stats,
        certificate,
        rrt: rrt.map(|(plan, _)| plan),
        note,
        cells: std::mem::take(&mut result.cells),
        planning,
        certification: t.elapsed().as_secs_f64(),
    }
}

/// The path of a found answer, as report points: RRT*'s when it planned.
pub fn path_of(p: &Proved) -> Option<(&[Point], f64)> {
    match (&p.status, &p.rrt) {
        (_, Some(plan)) => Some((plan.path.as_slice(), plan.length)),
        (CertifiedStatus::Found { path, length, .. }, None) => Some((path, *length)),
        _ => None,
    }
}

/// The loaded predicates as the planner's regions.
fn as_regions(regions: &mut [SandboxRegion]) -> Vec<&mut dyn Region> {
    regions.iter_mut().map(|r| r as &mut dyn Region).collect()
}
