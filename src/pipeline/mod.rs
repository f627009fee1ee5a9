//! The whole STPR pipeline for one scenario, in stages: the predicates loaded into
//! the sandbox ([`regions`]); then either the certified stage ([`prove`]: interval
//! verdicts on an adaptive cell decomposition, answers that are proofs or
//! `undecided`), or the paper's sampled method (point clouds in [`sample`], planning
//! in [`search`], the sampled certificate with counterexample refinement in
//! [`refine`]); and the report ([`report`]). A path that slips between samples is
//! refined away or reported `uncertified`, never `found`.

pub mod prove;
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
use stpr_runtime::Sandbox;

use crate::defaults;
use crate::generate::{generate_predicates, Generated};
use crate::llm::LlmConfig;
use crate::outcome::PlanOutcome;
use crate::scenario::{BodyModel, Scenario};

pub use regions::SandboxRegion;
pub use report::{PathCertificate, PlanReport, Timings};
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

/// How the constraints become space the planner avoids.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// Certified when every predicate is compiled, else random (with a warning that
    /// names the interpreted predicates).
    Auto,
    /// Interval evaluation of the compiled predicates decides cells of space: answers
    /// are proofs or `undecided` (every predicate must be compiled).
    Certified,
    /// The paper's method: K random points per region (or a lattice), a sampled
    /// certificate and counterexample refinement.
    Random,
}

impl Sampling {
    /// Every mode.
    pub const ALL: [Sampling; 3] = [Sampling::Auto, Sampling::Certified, Sampling::Random];

    /// The command-line name.
    pub fn as_str(self) -> &'static str {
        match self {
            Sampling::Auto => "auto",
            Sampling::Certified => "certified",
            Sampling::Random => "random",
        }
    }
}

impl FromStr for Sampling {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Sampling::ALL
            .into_iter()
            .find(|p| p.as_str() == s)
            .ok_or_else(|| format!("unknown sampling mode '{s}' (auto, certified or random)"))
    }
}

/// The mode a run used, in its report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanMode {
    /// Cells decided by interval evaluation; found and infeasible are proofs.
    Certified,
    /// The paper's sampling, with a sampled certificate.
    Sampled,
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
    /// Certified or sampled (see [`Sampling`]).
    pub sampling: Sampling,
    /// Certified mode: cells are not split below this side (metres).
    pub min_cell: f64,
    /// Certified mode: the most cells (quadtree leaves) the decomposition may have.
    pub max_cells: usize,
    /// Certified mode: seconds before the answer is undecided.
    pub time_limit: f64,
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
            sampling: Sampling::Auto,
            min_cell: defaults::MIN_CELL,
            max_cells: defaults::MAX_CELLS,
            time_limit: defaults::CERTIFIED_TIME_S,
        }
    }
}

/// The mode a run with these options uses on these regions, and a warning when the
/// default (certified) could not be used because some predicates are interpreted.
pub fn choose_mode(regions: &[SandboxRegion], opts: &PlanOptions) -> (PlanMode, Option<String>) {
    match opts.sampling {
        Sampling::Random => (PlanMode::Sampled, None),
        Sampling::Certified => (PlanMode::Certified, None),
        // The paper's lattice and its vanilla baseline keep the sampled method.
        Sampling::Auto if opts.lattice.is_some() || opts.no_constraints => {
            (PlanMode::Sampled, None)
        }
        Sampling::Auto => {
            let interpreted = prove::not_compiled(regions);
            if interpreted.is_empty() {
                (PlanMode::Certified, None)
            } else {
                (
                    PlanMode::Sampled,
                    Some(format!(
                        "not certified: {} not compiled, so the run sampled K = {} points per region and its certificate is sampled (a check, not a proof)",
                        interpreted.join(", "),
                        opts.k
                    )),
                )
            }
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
    let (mode, mode_warning) = choose_mode(regions, opts);
    let mut report = PlanReport {
        scenario: s.name.clone(),
        description: s.description.clone(),
        planner: opts.planner,
        body: problem.body,
        vanilla: opts.no_constraints,
        k: opts.k,
        seed: opts.seed,
        mode,
        status: PlanOutcome::Undecided,
        proof: false,
        message: None,
        path: Vec::new(),
        length: None,
        expected: s.expected,
        success: false,
        certificate: None,
        cells: None,
        undecided: None,
        refinements: 0,
        static_shapes: world.collisions.len(),
        clouds: Vec::new(),
        expansions: 0,
        stopped_by: None,
        cell_map: Vec::new(),
        timings: Timings::default(),
        audits: Vec::new(),
        warnings: Vec::new(),
        cloud_points: Vec::new(),
        bounds: problem.bounds,
    };
    match mode {
        PlanMode::Certified => run_certified(&problem, world, regions, opts, &mut report),
        PlanMode::Sampled => run_sampled(&problem, world, regions, opts, &mut report),
    }
    report.success = report.status.success(s.expected);
    report.timings.prompting = prompting_seconds;
    report.timings.total = started.elapsed().as_secs_f64() + prompting_seconds;
    report.audits = regions.iter().map(|r| r.predicate.audit()).collect();
    let notes = std::mem::take(&mut report.warnings);
    report.warnings = mode_warning
        .into_iter()
        .chain(notes)
        .chain(regions::warnings(&report.audits))
        .collect();
    report
}

fn run_certified(
    problem: &search::Problem,
    world: &World,
    regions: &mut [SandboxRegion],
    opts: &PlanOptions,
    report: &mut PlanReport,
) {
    use stpr_planner::certified::CertifiedStatus;
    let proved = prove::plan_proved(problem, world, regions, opts);
    let ok = proved.certificate.as_ref().map(|c| c.ok);
    report.status = PlanOutcome::from_certified(&proved.status, ok);
    report.proof = !opts.no_constraints
        && matches!(
            report.status,
            PlanOutcome::Found
                | PlanOutcome::Infeasible
                | PlanOutcome::InvalidStart
                | PlanOutcome::InvalidGoal
        );
    report.message =
        report::certified_message(report.status, &proved.status, proved.certificate.as_ref());
    report.warnings.extend(proved.note.clone());
    if let Some((path, length)) = prove::path_of(&proved) {
        report.path = path.iter().map(|q| [q.x, q.y, q.z]).collect();
        report.length = Some(length);
    }
    if let CertifiedStatus::Undecided {
        reason,
        mixed_cells,
        min_cell,
    } = &proved.status
    {
        report.undecided = Some(prove::Undecided {
            reason: reason.clone(),
            mixed_cells: mixed_cells.clone(),
            min_cell: *min_cell,
        });
    }
    report.expansions = match &proved.rrt {
        Some(plan) => plan.stats.expansions,
        None => proved.stats.rounds,
    };
    report.stopped_by = proved.rrt.as_ref().and_then(|p| p.stats.stopped_by);
    report.cells = Some(proved.stats);
    report.cell_map = proved.cells;
    report.certificate = proved.certificate.map(PathCertificate::Proof);
    report.timings.planning = proved.planning;
    report.timings.certification = proved.certification;
}

fn run_sampled(
    problem: &search::Problem,
    world: &World,
    regions: &mut [SandboxRegion],
    opts: &PlanOptions,
    report: &mut PlanReport,
) {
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
    report.timings.sampling = t.elapsed().as_secs_f64();

    let refined = refine::plan_and_certify(
        problem,
        world,
        regions,
        &mut clouds,
        &mut cloud_reports,
        opts,
    );
    let certified = refined.certificate.as_ref().map(|c| c.ok);
    report.status = PlanOutcome::from_status(&refined.status, certified);
    report.message = report::message(
        report.status,
        &refined.status,
        refined.certificate.as_ref(),
        problem.radius(),
        refined.refinements,
    );
    if let Some(p) = refined.status.plan() {
        report.path = p.path.iter().map(|q| [q.x, q.y, q.z]).collect();
        report.length = Some(p.length);
    }
    report.certificate = refined.certificate.map(PathCertificate::Sampled);
    report.refinements = refined.refinements;
    report.clouds = cloud_reports;
    report.expansions = refined.expansions;
    report.stopped_by = refined.status.stats().and_then(|s| s.stopped_by);
    report.timings.planning = refined.planning;
    report.timings.certification = refined.certification;
    report.cloud_points = clouds;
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
    if opts.sampling == Sampling::Certified {
        let interpreted = prove::not_compiled(&regions);
        if !interpreted.is_empty() {
            anyhow::bail!(
                "{}: --sampling certified needs every predicate compiled, and {} not (use --sampling random, the paper's method)",
                path.display(),
                interpreted.join(", ")
            );
        }
    }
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
