//! `stpr eval`: the paper's Table 1 (success, runtime, path length), Table 3 (runtime
//! breakdown) and the K-density table, as markdown, CSV and JSON.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::generate_cmd::LlmArgs;
use crate::pipeline::{PlanOptions, PlanReport, PlannerKind};
use crate::plan_cmd::{color_of, figure_for, plan_scenario, static_cloud};
use crate::plot;

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Scenario files (default: scenarios/s*.toml).
    pub scenarios: Vec<PathBuf>,
    /// Runs per configuration (seeds 0..N).
    #[arg(long, default_value_t = 10)]
    pub runs: u64,
    /// Points per constraint region; the first is used for Tables 1 and 3.
    #[arg(long, value_delimiter = ',', default_value = "1000,100,10000")]
    pub k: Vec<usize>,
    #[arg(
        long,
        value_delimiter = ',',
        value_enum,
        default_value = "astar,rrtstar"
    )]
    pub planners: Vec<PlannerKind>,
    #[arg(long, default_value = "eval-out")]
    pub out: PathBuf,
    /// RRT* iterations per run.
    #[arg(long, default_value_t = 20_000)]
    pub rrt_iterations: usize,
    #[command(flatten)]
    pub llm: LlmArgs,
}

#[derive(Serialize, Clone)]
pub struct Row {
    pub scenario: String,
    pub method: String,
    pub k: Option<usize>,
    pub runs: u64,
    pub successes: u64,
    pub mean_total_seconds: f64,
    pub mean_prompting: f64,
    pub mean_sampling: f64,
    pub mean_planning: f64,
    pub mean_certification: f64,
    pub mean_length: Option<f64>,
    pub mean_refinements: f64,
}

/// Planner, vanilla or not, and K (`None` for vanilla runs, which sample nothing).
type Config = (PlannerKind, bool, Option<usize>);

fn method(p: PlannerKind, vanilla: bool) -> String {
    color_of(p, vanilla).1.to_owned()
}

pub fn default_scenarios() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.extension().is_some_and(|x| x == "toml")
                        && p.file_name()
                            .and_then(|n| n.to_str())
                            .is_some_and(|n| n.starts_with('s'))
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn summarise(scenario: &str, method: String, k: Option<usize>, reports: &[PlanReport]) -> Row {
    let n = reports.len().max(1) as f64;
    let mean = |f: &dyn Fn(&PlanReport) -> f64| reports.iter().map(f).sum::<f64>() / n;
    // Lengths of every returned path; rows where none was valid mark them invalid (the
    // paper's dagger).
    let lengths: Vec<f64> = reports.iter().filter_map(|r| r.length).collect();
    Row {
        scenario: scenario.to_owned(),
        method,
        k,
        runs: reports.len() as u64,
        successes: reports.iter().filter(|r| r.success).count() as u64,
        mean_total_seconds: mean(&|r| r.timings.total),
        mean_prompting: mean(&|r| r.timings.prompting),
        mean_sampling: mean(&|r| r.timings.sampling),
        mean_planning: mean(&|r| r.timings.planning),
        mean_certification: mean(&|r| r.timings.certification),
        mean_length: (!lengths.is_empty())
            .then(|| lengths.iter().sum::<f64>() / lengths.len() as f64),
        mean_refinements: mean(&|r| r.refinements as f64),
    }
}

pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let scenarios = if args.scenarios.is_empty() {
        default_scenarios()
    } else {
        args.scenarios.clone()
    };
    anyhow::ensure!(!scenarios.is_empty(), "no scenario files given or found");
    let k_main = args.k[0];
    let sandbox = stpr_runtime::Sandbox::new()?;
    std::fs::create_dir_all(&args.out)?;
    let configs_per_seed = args.planners.len() * (1 + args.k.len());
    let bar = ProgressBar::new(scenarios.len() as u64 * args.runs * configs_per_seed as u64);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} {msg} [{elapsed}]").unwrap());
    let mut table1 = Vec::new();
    let mut density = Vec::new();
    let mut all_reports = Vec::new();
    for path in &scenarios {
        let mut by_config: Vec<(Config, Vec<PlanReport>)> = Vec::new();
        let mut last_ran = None;
        for &planner in &args.planners {
            for vanilla_or_k in std::iter::once(None).chain(args.k.iter().map(|k| Some(*k))) {
                let mut reports = Vec::new();
                for seed in 0..args.runs {
                    let opts = PlanOptions {
                        planner,
                        k: vanilla_or_k.unwrap_or(k_main),
                        seed,
                        no_constraints: vanilla_or_k.is_none(),
                        rrt_iterations: args.rrt_iterations,
                        ..Default::default()
                    };
                    bar.set_message(format!(
                        "{} {}",
                        path.file_stem().and_then(|s| s.to_str()).unwrap_or(""),
                        method(planner, opts.no_constraints)
                    ));
                    let ran = plan_scenario(path, &args.llm, &opts, &sandbox)?;
                    reports.push(ran.report.clone());
                    if seed == 0 && vanilla_or_k.is_none_or(|k| k == k_main) {
                        last_ran = Some(ran);
                    }
                    bar.inc(1);
                }
                by_config.push(((planner, vanilla_or_k.is_none(), vanilla_or_k), reports));
            }
        }
        let scen_name = by_config[0].1[0].scenario.clone();
        for ((planner, vanilla, k), reports) in &by_config {
            let row = summarise(&scen_name, method(*planner, *vanilla), *k, reports);
            if *vanilla || *k == Some(k_main) {
                table1.push(row.clone());
            }
            if !*vanilla {
                density.push(row);
            }
            all_reports.extend(reports.iter().cloned());
        }
        // The paper's figure: all four methods' first-seed paths on one plot.
        if let Some(ran) = last_ran {
            let statics = static_cloud(&ran.world, 150);
            let stpr_points: Vec<_> = by_config
                .iter()
                .find(|((_, v, k), _)| !*v && *k == Some(k_main))
                .map(|(_, r)| r[0].cloud_points.iter().flatten().copied().collect())
                .unwrap_or_default();
            let lines = by_config
                .iter()
                .filter(|((_, v, k), _)| *v || *k == Some(k_main))
                .map(|((p, v, _), r)| {
                    let (color, label) = color_of(*p, *v);
                    plot::PathLine {
                        label: label.into(),
                        color,
                        path: r[0].path.clone(),
                    }
                })
                .collect();
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("scenario");
            let fig = figure_for(&ran, &statics, &stpr_points, lines);
            plot::draw(&fig, &args.out.join(format!("{stem}.png")))?;
            plot::draw(&fig, &args.out.join(format!("{stem}.svg")))?;
        }
    }
    bar.finish_and_clear();

    let md = markdown(&table1, &density, args.runs, k_main);
    print!("{md}");
    std::fs::write(args.out.join("tables.md"), &md)?;
    std::fs::write(args.out.join("table1.csv"), csv(&table1))?;
    std::fs::write(args.out.join("k_density.csv"), csv(&density))?;
    std::fs::write(
        args.out.join("eval.json"),
        serde_json::to_string_pretty(
            &serde_json::json!({"runs": args.runs, "k": args.k, "table1": table1, "k_density": density, "reports": all_reports}),
        )?,
    )?;
    println!(
        "\nwrote {}/tables.md, table1.csv, k_density.csv, eval.json and one plot per scenario",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn fmt_len(r: &Row) -> String {
    match r.mean_length {
        Some(l) if r.successes == 0 => format!("{l:.2}†"),
        Some(l) => format!("{l:.2}"),
        None => "∞ (no path)".into(),
    }
}

pub fn markdown(table1: &[Row], density: &[Row], runs: u64, k: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Table 1: success ratio, total runtime (s) and path length (m), {runs} runs, K = {k}\n"
    );
    let _ = writeln!(
        s,
        "| scenario | method | success | total runtime | path length |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- |");
    for r in table1 {
        let _ = writeln!(
            s,
            "| {} | {} | {}/{} | {:.3} | {} |",
            r.scenario,
            r.method,
            r.successes,
            r.runs,
            r.mean_total_seconds,
            fmt_len(r)
        );
    }
    let _ = writeln!(s, "\n### Table 3: STPR runtime breakdown (s), K = {k}\n");
    let _ = writeln!(
        s,
        "| scenario | method | prompting | sampling | planning | certification | total |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- |");
    for r in table1.iter().filter(|r| r.method.starts_with("STPR")) {
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
            r.scenario,
            r.method,
            r.mean_prompting,
            r.mean_sampling,
            r.mean_planning,
            r.mean_certification,
            r.mean_total_seconds
        );
    }
    let _ = writeln!(
        s,
        "\n### Point-cloud density: success and runtime against K ({runs} runs)\n"
    );
    let _ = writeln!(
        s,
        "| scenario | method | K | success | total runtime | refinements (mean) |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- |");
    let mut d = density.to_vec();
    d.sort_by(|a, b| {
        (a.scenario.clone(), a.method.clone(), a.k).cmp(&(
            b.scenario.clone(),
            b.method.clone(),
            b.k,
        ))
    });
    for r in &d {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {}/{} | {:.3} | {:.2} |",
            r.scenario,
            r.method,
            r.k.unwrap_or(0),
            r.successes,
            r.runs,
            r.mean_total_seconds,
            r.mean_refinements
        );
    }
    s
}

fn csv(rows: &[Row]) -> String {
    let mut s = String::from("scenario,method,k,runs,successes,mean_total_seconds,mean_prompting,mean_sampling,mean_planning,mean_certification,mean_length,mean_refinements\n");
    for r in rows {
        let _ = writeln!(
            s,
            "\"{}\",{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{},{:.3}",
            r.scenario,
            r.method,
            r.k.map(|k| k.to_string()).unwrap_or_default(),
            r.runs,
            r.successes,
            r.mean_total_seconds,
            r.mean_prompting,
            r.mean_sampling,
            r.mean_planning,
            r.mean_certification,
            r.mean_length.map(|l| format!("{l:.4}")).unwrap_or_default(),
            r.mean_refinements
        );
    }
    s
}
