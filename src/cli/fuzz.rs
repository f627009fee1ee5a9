//! `stpr fuzz`: random and edge-case points thrown at a predicate; every finding with
//! an input that reproduces it.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use stpr::fuzz::{fuzz_sandbox, fuzz_source, FuzzConfig};
use stpr::{defaults, read_source};

use super::args::LimitArgs;
use super::term::clean;

#[derive(Args, Clone, Debug)]
pub struct FuzzArgs {
    /// The predicate's Python source.
    pub predicate: PathBuf,
    /// Random points (the edge points come on top).
    #[arg(long, default_value_t = defaults::FUZZ_CASES)]
    pub cases: usize,
    #[arg(long, default_value_t = defaults::SEED)]
    pub seed: u64,
    /// Pick is_in_constraints_<OBJECT> when the file defines several.
    #[arg(long)]
    pub object: Option<String>,
    #[command(flatten)]
    pub limits: LimitArgs,
    /// Print the findings as one JSON object.
    #[arg(long)]
    pub json: bool,
}

impl From<&FuzzArgs> for FuzzConfig {
    fn from(a: &FuzzArgs) -> Self {
        FuzzConfig {
            cases: a.cases,
            seed: a.seed,
            object: a.object.clone(),
        }
    }
}

pub fn run(args: &FuzzArgs) -> anyhow::Result<ExitCode> {
    let source = read_source(&args.predicate)?;
    let sandbox = super::noted(fuzz_sandbox((&args.limits).into(), args.limits.tier.tier))?;
    let file = args.predicate.display().to_string();
    let report = fuzz_source(&sandbox, &file, &source, &args.into());
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let n = report.findings.len();
        println!(
            "fuzzed {file} with {} cases: {n} finding{}",
            report.cases,
            if n == 1 { "" } else { "s" }
        );
        for f in &report.findings {
            println!(
                "  {:<22} x{:<6} input {}",
                f.kind.as_str(),
                f.count,
                f.input.as_deref().unwrap_or("-")
            );
            // The last line of a traceback says what happened.
            if let Some(line) = f.message.lines().rfind(|l| !l.trim().is_empty()) {
                println!("      {}", clean(line.trim()));
            }
        }
    }
    Ok(if report.findings.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
