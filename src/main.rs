//! `stpr`: plan robot paths that obey plain-language "don't do that" constraints.
//!
//! This binary is thin wiring: the sandbox lives in `stpr-runtime`, the geometry and
//! planners in `stpr-planner`. Exit codes: 0 done, 1 the subject failed (a predicate
//! rejected or stopped by a limit, fuzz findings, no path), 2 usage or input errors.

mod audit_cmd;
mod bench_cmd;
mod bench_planner;
mod eval_cmd;
mod export;
mod fuzz_cmd;
mod generate;
mod generate_cmd;
mod llm;
mod pipeline;
mod plan_cmd;
mod plot;
mod points;
mod prompts;
mod scenario;
mod world_cmd;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "stpr",
    version,
    about = "Plan robot paths that obey \"don't do that\" constraints; LLM-written predicates run in a wasm sandbox."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a predicate on sample points in the sandbox and print its audit.
    Audit(audit_cmd::AuditArgs),
    /// Throw random and edge-case points at a predicate and report every finding.
    Fuzz(fuzz_cmd::FuzzArgs),
    /// Measure the sandbox (and compare it with python3 and native code).
    Bench(bench_cmd::BenchArgs),
    /// List every collision element of a Gazebo SDF world with its world bounding box.
    World(world_cmd::WorldArgs),
    /// Run A* on every problem of a MovingAI scenario and check the optimal lengths.
    Movingai(world_cmd::MovingAiArgs),
    /// Plan a scenario end to end: predicates, sampling, planning, certificate.
    Plan(plan_cmd::PlanArgs),
    /// Reproduce the paper's tables over scenarios, planners, seeds and K.
    Eval(eval_cmd::EvalArgs),
    /// Print the rendered prompts of a scenario.
    Prompt(generate_cmd::PromptArgs),
    /// Ask the LLM for a scenario's predicates, validate them in the sandbox, write them.
    Generate(generate_cmd::GenerateArgs),
    /// Store a reply for offline replay.
    #[command(subcommand)]
    Replies(RepliesCommand),
    /// The offline demo: audits and fuzzes the bundled example predicates.
    Demo(DemoArgs),
}

/// Sandbox limits shared by the commands that run predicates.
#[derive(Args, Clone, Debug)]
pub struct LimitArgs {
    /// Fuel one point may use (default 10,000,000; about 12 fuel per ns).
    #[arg(long, value_name = "F")]
    pub fuel: Option<u64>,
    /// Linear memory cap of the guest, MiB (default 256).
    #[arg(long, value_name = "M")]
    pub memory_mb: Option<u64>,
    /// Wall-clock deadline of one call into the sandbox, ms (default 10,000).
    #[arg(long, value_name = "T")]
    pub deadline_ms: Option<u64>,
}

impl LimitArgs {
    pub fn limits(&self) -> stpr_runtime::Limits {
        let mut l = stpr_runtime::Limits::default();
        if let Some(f) = self.fuel {
            l.fuel_per_point = f;
        }
        if let Some(m) = self.memory_mb {
            l.memory_bytes = m << 20;
        }
        if let Some(t) = self.deadline_ms {
            l.deadline = std::time::Duration::from_millis(t);
        }
        l
    }

    pub fn sandbox(&self) -> anyhow::Result<stpr_runtime::Sandbox> {
        stpr_runtime::Sandbox::with_options(stpr_runtime::SandboxOptions {
            limits: self.limits(),
            ..Default::default()
        })
    }
}

#[derive(Subcommand)]
enum RepliesCommand {
    /// Store a first-turn reply for one constraint, keyed by the prompt as rendered now.
    Add(generate_cmd::RepliesArgs),
}

/// Where live LLM replies are cached.
pub fn llm_cache_dir() -> Option<PathBuf> {
    stpr_runtime::default_cache_dir().map(|d| d.join("replies"))
}

#[derive(Args)]
struct DemoArgs {
    /// Where the demo writes its outputs.
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
}

/// An error in what the user gave us (exit 2), as opposed to a failing subject (exit 1).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for UsageError {}

pub fn read_source(path: &std::path::Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).map_err(|e| {
        UsageError(format!(
            "cannot read predicate file {}: {e}",
            path.display()
        ))
        .into()
    })
}

fn main() -> ExitCode {
    // Die quietly when the reader of our output goes away (`stpr plan ... | head`), as
    // Unix tools do, instead of panicking on a broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Audit(a) => audit_cmd::run(&a),
        Command::Fuzz(a) => fuzz_cmd::run(&a),
        Command::Bench(a) => bench_cmd::run(&a),
        Command::World(a) => world_cmd::world(&a),
        Command::Movingai(a) => world_cmd::movingai(&a),
        Command::Plan(a) => plan_cmd::run(&a),
        Command::Eval(a) => eval_cmd::run(&a),
        Command::Prompt(a) => generate_cmd::prompt(&a),
        Command::Generate(a) => generate_cmd::generate(&a),
        Command::Replies(RepliesCommand::Add(a)) => generate_cmd::replies_add(&a),
        Command::Demo(a) => demo(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("stpr: error: {e:#}");
            if e.downcast_ref::<UsageError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

fn demo(args: &DemoArgs) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(&args.out)?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    println!("== stpr demo: S1-S4 and a TurtleBot3-house scenario, end to end and offline");
    println!("   (the LLM's replies are replayed from scenarios/*.replies.json; see the README)\n");
    let mut scenarios = eval_cmd::default_scenarios();
    scenarios.push(root.join("scenarios/tb3_house_wet_floor.toml"));
    eval_cmd::run(&eval_cmd::EvalArgs {
        scenarios,
        runs: 1,
        k: vec![1000],
        planners: vec![pipeline::PlannerKind::Astar, pipeline::PlannerKind::Rrtstar],
        out: args.out.clone(),
        rrt_iterations: 20_000,
        llm: generate_cmd::LlmArgs::replay_defaults(),
    })?;
    let dir = root.join("examples/predicates");
    println!(
        "\n== the sandbox: an audit and a fuzz run of bundled predicates ({})",
        dir.display()
    );
    println!("\n-- stpr audit examples/predicates/fireplace.py");
    audit_cmd::run(&audit_cmd::AuditArgs::for_demo(
        dir.join("fireplace.py"),
        args.out.join("fireplace.verdicts"),
        args.out.join("audit.jsonl"),
    ))?;
    println!("\n-- stpr fuzz examples/predicates/flaky.py");
    fuzz_cmd::run(&fuzz_cmd::FuzzArgs::for_demo(dir.join("flaky.py")))?;
    println!(
        "\nwrote {}: one plot per scenario (PNG and SVG), tables.md, CSV and JSON",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
