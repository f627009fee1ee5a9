//! `stpr plan`: one scenario end to end.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use stpr::defaults;
use stpr::export;
use stpr::pipeline::{
    plan_scenario, PathCertificate, PlanMode, PlanOptions, PlanReport, PlannerKind, Sampling,
};
use stpr::scenario::BodyModel;
use stpr::InputError;

use super::args::{
    at_least_one, body_parser, planner_parser, positive, sampling_parser, LlmArgs, TierArg,
};
use super::term::clean;

#[derive(Args, Debug)]
#[command(after_help = stpr::outcome::EXIT_CODES)]
pub struct PlanArgs {
    pub scenario: PathBuf,
    #[arg(long, default_value = "astar", value_parser = planner_parser())]
    pub planner: PlannerKind,
    /// certified: interval proofs on a cell decomposition (found and infeasible are
    /// proofs, else undecided); random: the paper's K samples per region; auto:
    /// certified when every predicate compiled (and neither --lattice nor
    /// --no-constraints is given), else random.
    #[arg(long, default_value = "auto", value_parser = sampling_parser())]
    pub sampling: Sampling,
    /// Certified mode: cells are not split below this side (m).
    #[arg(long, default_value_t = defaults::MIN_CELL, value_parser = positive)]
    pub min_cell: f64,
    /// Certified mode: the most cells the decomposition may have; past it the answer
    /// is undecided.
    #[arg(long, default_value_t = defaults::MAX_CELLS, value_parser = at_least_one)]
    pub max_cells: usize,
    /// Certified mode: seconds before the answer is undecided.
    #[arg(long, default_value_t = defaults::CERTIFIED_TIME_S, value_parser = positive)]
    pub time_limit: f64,
    /// Points sampled per constraint region (the paper's K; sampled mode).
    #[arg(long, default_value_t = defaults::K, value_parser = at_least_one)]
    pub k: usize,
    #[arg(long, default_value_t = defaults::SEED)]
    pub seed: u64,
    /// The paper's vanilla baseline: ignore the constraints when planning (the path is
    /// still certified against them).
    #[arg(long)]
    pub no_constraints: bool,
    /// Sample constraints on a lattice of this spacing (m) instead of K random points;
    /// the clearance check adds its covering radius.
    #[arg(long, value_name = "SPACING", value_parser = positive)]
    pub lattice: Option<f64>,
    /// RRT*'s iteration budget (it returns its best path when the budget is spent).
    #[arg(long, default_value_t = defaults::RRT_ITERATIONS, value_parser = at_least_one)]
    pub rrt_iterations: usize,
    /// The robot's body: the upright cylinder (Nav2's model, the scenario default) or
    /// the paper's sphere at the planning height. Overrides the scenario's `body`.
    #[arg(long, value_parser = body_parser())]
    pub body: Option<BodyModel>,
    /// Rounds of certificate counterexamples added to the clouds and planned again
    /// before a path that still fails is reported uncertified.
    #[arg(long, default_value_t = defaults::MAX_REFINEMENTS)]
    pub max_refinements: u32,
    #[command(flatten)]
    pub llm: LlmArgs,
    #[command(flatten)]
    pub tier: TierArg,
    #[arg(long)]
    pub json: bool,
    /// Top-down plot (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Write the path (JSON, nav_msgs/Path YAML), the Nav2 keepout mask, the clouds
    /// (PCD, PLY), the plot and report.json here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

impl From<&PlanArgs> for PlanOptions {
    fn from(a: &PlanArgs) -> Self {
        PlanOptions {
            planner: a.planner,
            k: a.k,
            seed: a.seed,
            no_constraints: a.no_constraints,
            lattice: a.lattice,
            rrt_iterations: a.rrt_iterations,
            max_refinements: a.max_refinements,
            body: a.body,
            sampling: a.sampling,
            min_cell: a.min_cell,
            max_cells: a.max_cells,
            time_limit: a.time_limit,
        }
    }
}

pub fn run(args: &PlanArgs) -> anyhow::Result<ExitCode> {
    let sandbox = args.tier.sandbox()?;
    let mut ran = match plan_scenario(&args.scenario, &(&args.llm).into(), &args.into(), &sandbox) {
        Ok(r) => r,
        Err(e) if e.downcast_ref::<InputError>().is_some() => return Err(e),
        Err(e) if args.json => {
            let error = serde_json::json!({"status": "error", "message": format!("{e:#}")});
            println!("{}", serde_json::to_string_pretty(&error)?);
            return Ok(ExitCode::from(1));
        }
        Err(e) => return Err(e),
    };
    if args.plot.is_some() || args.out.is_some() {
        let statics = export::static_cloud(&ran.world, export::STATIC_POINTS_PER_OBJECT);
        if let Some(p) = &args.plot {
            export::plot_run(&ran, &statics, p)?;
        }
        if let Some(dir) = &args.out {
            export::write_outputs(dir, &mut ran, &statics)?;
        }
    }
    let r = &ran.report;
    if args.json {
        println!("{}", serde_json::to_string_pretty(r)?);
    } else {
        print!("{}", summary(r));
    }
    Ok(ExitCode::from(r.exit_code()))
}

/// The human-readable report.
fn summary(r: &PlanReport) -> String {
    let mode = match (r.mode, r.proof) {
        (PlanMode::Certified, true) => "certified, proved",
        (PlanMode::Certified, false) => "certified, not proved",
        (PlanMode::Sampled, _) => "sampled",
    };
    let mut s = format!("{} — {} ({}, {mode})\n", r.scenario, r.status, r.method());
    if let Some(l) = r.length {
        s += &format!("  path: {} points, {:.2} m\n", r.path.len(), l);
    }
    match &r.certificate {
        Some(PathCertificate::Sampled(c)) => {
            s += &format!(
                "  certificate (sampled): {} ({} points checked, {} violations)\n",
                if c.ok { "ok" } else { "FAILED" },
                c.checked_points,
                c.violations.len()
            )
        }
        Some(PathCertificate::Proof(c)) => {
            s += &format!(
                "  certificate (proof): {} ({} boxes allowed, {} not)\n",
                if c.ok { "ok" } else { "FAILED" },
                c.allowed_boxes,
                c.unproved.len()
            )
        }
        None => {}
    }
    if let Some(c) = &r.cells {
        s += &format!(
            "  cells: {} ({} free, {} blocked, {} undecided; smallest {:.4} m), {} box queries\n",
            c.cells, c.free, c.blocked, c.mixed, c.min_cell, c.box_queries
        );
    }
    if let Some(m) = &r.message {
        s += &format!("  {}\n", clean(m));
    }
    for w in &r.warnings {
        s += &format!("  warning: {}\n", clean(w));
    }
    for a in &r.audits {
        s += &format!(
            "  {}: {} tier{}\n",
            clean(&a.function),
            a.tier,
            a.tier_reason
                .as_deref()
                .map(|why| format!(" ({})", clean(why)))
                .unwrap_or_default()
        );
    }
    if r.mode == PlanMode::Sampled {
        s += &format!("  clouds: {}; refinements {}\n", clouds(r), r.refinements);
    }
    if let Some(why) = r.stopped_by {
        s += &format!("  search stopped by: {}\n", why.replace('_', " "));
    }
    s += &format!(
        "  expected {:?}: {}\n",
        r.expected,
        if r.success { "success" } else { "failure" }
    );
    let t = &r.timings;
    s += &format!(
        "  time: prompting {:.3} s, sampling {:.3} s, planning {:.3} s, certification {:.3} s, total {:.3} s\n",
        t.prompting, t.sampling, t.planning, t.certification, t.total
    );
    s
}

fn clouds(r: &PlanReport) -> String {
    r.clouds
        .iter()
        .map(|c| format!("{} {} pts", c.object, c.points))
        .collect::<Vec<_>>()
        .join(", ")
}
