//! The whole STPR pipeline for one scenario, in stages: the predicates loaded into
//! the sandbox ([`regions`]), point clouds ([`sample`]), planning ([`search`]), the
//! certificate with counterexample refinement ([`refine`]) and the report
//! ([`report`]). A path that slips between samples is refined away or reported
//! `uncertified`, never `found`.

pub mod refine;
pub mod regions;
pub mod report;
pub mod sample;
pub mod search;

use std::path::Path;
use std::str::FromStr;
use std::time::Instant;

use serde::Serialize;
use stpr_planner::world::World;
use stpr_runtime::{Audit, Sandbox};

use crate::defaults;
use crate::generate::{generate_predicates, Generated};
use crate::llm::LlmConfig;
use crate::outcome::PlanOutcome;
use crate::scenario::{BodyModel, Scenario};

pub use regions::SandboxRegion;
pub use report::{PlanReport, Timings};
pub use sample::CloudReport;

/// The planner of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerKind {
    /// A* on a lattice through the start (proves infeasibility on the lattice).
    Astar,
    /// RRT* (proves nothing when it finds no path).
    Rrtstar,
}

impl PlannerKind {
    /// Every planner, in the order of the paper's tables.
    pub const ALL: [PlannerKind; 2] = [PlannerKind::Astar, PlannerKind::Rrtstar];

    /// The command-line name.
    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::Astar => "astar",
            PlannerKind::Rrtstar => "rrtstar",
        }
    }

    /// The method as the paper names it.
    pub fn method(self, vanilla: bool) -> &'static str {
        match (self, vanilla) {
            (PlannerKind::Astar, true) => "vanilla A*",
            (PlannerKind::Rrtstar, true) => "vanilla RRT*",
            (PlannerKind::Astar, false) => "STPR-A*",
            (PlannerKind::Rrtstar, false) => "STPR-RRT*",
        }
    }
}

impl FromStr for PlannerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        PlannerKind::ALL
            .into_iter()
            .find(|p| p.as_str() == s)
            .ok_or_else(|| format!("unknown planner '{s}' (astar or rrtstar)"))
    }
}

/// How one run samples and plans.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    /// A* or RRT*.
    pub planner: PlannerKind,
    /// Points kept per constraint region (the paper's K).
    pub k: usize,
    /// Seed of the samplers and of RRT*.
    pub seed: u64,
    /// The paper's vanilla baseline: plan around static obstacles only (the path is
    /// still certified against the constraints, to show what it violates).
    pub no_constraints: bool,
    /// RRT*'s iteration budget.
    pub rrt_iterations: usize,
    /// Sample constraint regions on a lattice of this spacing instead of K random
    /// points; the clearance check then adds the lattice's covering radius (see the
    /// planner's validity module for what that guarantees).
    pub lattice: Option<f64>,
    /// Refinement rounds: certificate counterexamples added to the clouds, replanned.
    pub max_refinements: u32,
    /// The body model, overriding the scenario's (the paper's tables use the sphere).
    pub body: Option<BodyModel>,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            planner: PlannerKind::Astar,
            k: defaults::K,
            seed: defaults::SEED,
            no_constraints: false,
            rrt_iterations: defaults::RRT_ITERATIONS,
            lattice: None,
            max_refinements: defaults::MAX_REFINEMENTS,
            body: None,
        }
    }
}

/// Runs every stage on predicates already loaded as regions.
pub fn run(
    s: &Scenario,
    world: &World,
    regions: &mut [SandboxRegion],
    prompting_seconds: f64,
    opts: &PlanOptions,
) -> PlanReport {
    let started = Instant::now();
    let problem = search::Problem::new(s, world, opts.body);

    let t = Instant::now();
    let (mut clouds, mut cloud_reports) = if opts.no_constraints {
        (vec![Vec::new(); regions.len()], Vec::new())
    } else {
        sample::sample_clouds(
            regions,
            &problem.bounds,
            problem.reach(),
            problem.z_band(),
            opts,
        )
    };
    let sampling = t.elapsed().as_secs_f64();

    let refined = refine::plan_and_certify(
        &problem,
        world,
        regions,
        &mut clouds,
        &mut cloud_reports,
        opts,
    );
    let certified = refined.certificate.as_ref().map(|c| c.ok);
    let outcome = PlanOutcome::from_status(&refined.status, certified);
    let message = report::message(
        outcome,
        &refined.status,
        refined.certificate.as_ref(),
        problem.radius(),
        refined.refinements,
    );
    let plan = refined.status.plan();
    let audits: Vec<Audit> = regions.iter().map(|r| r.predicate.audit()).collect();
    PlanReport {
        scenario: s.name.clone(),
        description: s.description.clone(),
        planner: opts.planner,
        body: problem.body,
        vanilla: opts.no_constraints,
        k: opts.k,
        seed: opts.seed,
        status: outcome,
        message,
        path: plan
            .map(|p| p.path.iter().map(|q| [q.x, q.y, q.z]).collect())
            .unwrap_or_default(),
        length: plan.map(|p| p.length),
        expected: s.expected,
        success: outcome.success(s.expected),
        certificate: refined.certificate,
        refinements: refined.refinements,
        static_shapes: world.collisions.len(),
        clouds: cloud_reports,
        expansions: refined.expansions,
        timings: Timings {
            prompting: prompting_seconds,
            sampling,
            planning: refined.planning,
            certification: refined.certification,
            total: started.elapsed().as_secs_f64() + prompting_seconds,
        },
        warnings: regions::warnings(&audits),
        audits,
        cloud_points: clouds,
        bounds: problem.bounds,
    }
}

/// A finished run with what it was made of, for exports and plots.
pub struct PlanRun {
    /// The scenario.
    pub scenario: Scenario,
    /// Its world.
    pub world: World,
    /// The report.
    pub report: PlanReport,
    /// The validated predicates the run used.
    pub generated: Vec<Generated>,
    /// The same predicates, loaded: the exports ask them again.
    pub regions: Vec<SandboxRegion>,
}

/// Loads a scenario and its world, generates (or replays) and validates the
/// predicates, loads each once, and runs the pipeline.
pub fn plan_scenario(
    path: &Path,
    llm: &LlmConfig,
    opts: &PlanOptions,
    sandbox: &Sandbox,
) -> anyhow::Result<PlanRun> {
    let (scenario, world) = Scenario::load_with_world(path)?;
    let (results, transcript) = generate_predicates(&scenario, &world, llm, sandbox)?;
    let mut generated = Vec::new();
    for g in results {
        match g {
            Ok(g) => generated.push(g),
            Err(e) => anyhow::bail!("{}: constraint generation failed: {e}", path.display()),
        }
    }
    let mut regions = regions::load_regions(&generated, sandbox)?;
    let report = run(
        &scenario,
        &world,
        &mut regions,
        transcript.prompting_seconds,
        opts,
    );
    Ok(PlanRun {
        scenario,
        world,
        report,
        generated,
        regions,
    })
}
