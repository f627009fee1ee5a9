//! `stpr eval`: the paper's tables over scenarios, planners, seeds and K.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use stpr::defaults;
use stpr::eval::{run_eval, EvalConfig};
use stpr::pipeline::PlannerKind;
use stpr::scenario::BodyModel;

use super::args::{at_least_one, body_parser, planner_parser, LlmArgs, TierArg};

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Scenario files (default: scenarios/s*.toml).
    pub scenarios: Vec<PathBuf>,
    /// Runs per configuration (seeds 0..N).
    #[arg(long, default_value_t = defaults::EVAL_RUNS, value_parser = clap::value_parser!(u64).range(1..))]
    pub runs: u64,
    /// Points per constraint region; the first is used for Tables 1 and 3.
    #[arg(long, value_delimiter = ',', default_values_t = defaults::EVAL_K, value_parser = at_least_one)]
    pub k: Vec<usize>,
    #[arg(long, value_delimiter = ',', default_values = ["astar", "rrtstar"], value_parser = planner_parser())]
    pub planners: Vec<PlannerKind>,
    #[arg(long, default_value = defaults::EVAL_OUT)]
    pub out: PathBuf,
    /// RRT* iterations per run.
    #[arg(long, default_value_t = defaults::RRT_ITERATIONS, value_parser = at_least_one)]
    pub rrt_iterations: usize,
    /// The robot's body, overriding the scenarios' (`sphere` reproduces the paper's
    /// model).
    #[arg(long, value_parser = body_parser())]
    pub body: Option<BodyModel>,
    /// With --llm openai: compare these models (comma-separated), each asked --runs
    /// times per scenario, instead of the tables of --model alone.
    #[arg(long, value_delimiter = ',')]
    pub models: Vec<String>,
    #[command(flatten)]
    pub llm: LlmArgs,
    #[command(flatten)]
    pub tier: TierArg,
}

impl From<&EvalArgs> for EvalConfig {
    fn from(a: &EvalArgs) -> Self {
        EvalConfig {
            scenarios: a.scenarios.clone(),
            runs: a.runs,
            k: a.k.clone(),
            planners: a.planners.clone(),
            out: a.out.clone(),
            rrt_iterations: a.rrt_iterations,
            body: a.body,
            llm: (&a.llm).into(),
            models: a.models.clone(),
        }
    }
}

pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    run_on(&args.into(), args.tier.sandbox()?)
}

/// Runs an evaluation with a progress bar and prints its tables.
pub fn run_config(cfg: &EvalConfig) -> anyhow::Result<ExitCode> {
    run_on(cfg, super::default_sandbox()?)
}

fn run_on(cfg: &EvalConfig, sandbox: stpr_runtime::Sandbox) -> anyhow::Result<ExitCode> {
    let bar = ProgressBar::new(0);
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {pos}/{len} {msg} [{elapsed}]",
    )?);
    let mut started = false;
    let result = run_eval(cfg, &sandbox, &mut |label, total| {
        if !started {
            bar.set_length(total);
            started = true;
        } else {
            bar.inc(1);
        }
        bar.set_message(label.to_owned());
    });
    bar.finish_and_clear();
    let result = result?;
    print!("{}", result.markdown);
    if !result.models.is_empty() {
        println!(
            "\nwrote {}/models.md, models.csv, models.json and runs.json (every request)",
            cfg.out.display()
        );
    } else {
        println!(
            "\nwrote {}/tables.md, table1.csv, k_density.csv, eval.json{} and one plot per scenario",
            cfg.out.display(),
            if result.runs.is_empty() { "" } else { ", runs.json (every request)" }
        );
    }
    Ok(ExitCode::SUCCESS)
}
