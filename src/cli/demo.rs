//! `stpr demo`: every bundled scenario end to end, then an audit and a fuzz run of
//! bundled predicates; offline, a few seconds.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use stpr::eval::{default_scenarios, EvalConfig};
use stpr::{defaults, repo_path};

use super::args::LimitArgs;
use super::audit::AuditArgs;
use super::fuzz::FuzzArgs;

#[derive(Args)]
pub struct DemoArgs {
    /// Where the demo writes its outputs.
    #[arg(long, default_value = defaults::DEMO_OUT)]
    pub out: PathBuf,
}

pub fn run(args: &DemoArgs) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(&args.out)?;
    println!(
        "== stpr demo: S1-S4, two TurtleBot3-house scenarios and an AWS-house one, end to end and offline"
    );
    println!("   (the LLM's replies are replayed from scenarios/*.replies.json; see the README)\n");
    let mut scenarios = default_scenarios();
    scenarios.push(repo_path("scenarios/tb3_house_wet_floor.toml"));
    scenarios.push(repo_path("scenarios/tb3_house_fireplace.toml"));
    scenarios.push(repo_path("scenarios/aws_house_carpet.toml"));
    super::eval::run_config(&EvalConfig {
        scenarios,
        runs: 1,
        k: vec![defaults::K],
        out: args.out.clone(),
        ..Default::default()
    })?;
    let dir = repo_path("examples/predicates");
    println!(
        "\n== the sandbox: an audit and a fuzz run of bundled predicates ({})",
        dir.display()
    );
    println!("\n-- stpr audit examples/predicates/fireplace.py");
    super::audit::run(&AuditArgs {
        predicate: dir.join("fireplace.py"),
        points: 2000,
        seed: defaults::SEED,
        bbox: None,
        points_file: None,
        verdicts_out: Some(args.out.join("fireplace.verdicts")),
        object: None,
        audit_log: Some(args.out.join("audit.jsonl")),
        limits: LimitArgs::default(),
        json: false,
    })?;
    println!("\n-- stpr fuzz examples/predicates/flaky.py");
    super::fuzz::run(&FuzzArgs {
        predicate: dir.join("flaky.py"),
        cases: defaults::FUZZ_CASES,
        seed: defaults::SEED,
        object: None,
        limits: LimitArgs::default(),
        json: false,
    })?;
    println!(
        "\nwrote {}: one plot per scenario (PNG and SVG), tables.md, CSV and JSON",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
