//! `stpr eval`'s work: the paper's Table 1 (success, runtime, path length), Table 3
//! (runtime breakdown) and the K-density table, as markdown, CSV and JSON, with one
//! plot per scenario.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use stpr_runtime::Sandbox;

use crate::defaults;
use crate::export::{self, plot};
use crate::llm::LlmConfig;
use crate::pipeline::{plan_scenario, PlanOptions, PlanReport, PlannerKind};
use crate::scenario::BodyModel;

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct EvalConfig {
    /// Scenario files (empty: the bundled S1-S4).
    pub scenarios: Vec<PathBuf>,
    /// Runs per configuration (seeds 0..N); at least 1.
    pub runs: u64,
    /// Points per region; the first is used for Tables 1 and 3. Not empty.
    pub k: Vec<usize>,
    /// The planners, each run vanilla and STPR.
    pub planners: Vec<PlannerKind>,
    /// Where tables and plots go.
    pub out: PathBuf,
    /// RRT* iterations per run.
    pub rrt_iterations: usize,
    /// The body model, overriding the scenarios'.
    pub body: Option<BodyModel>,
    /// The LLM side.
    pub llm: LlmConfig,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            scenarios: vec![],
            runs: defaults::EVAL_RUNS,
            k: defaults::EVAL_K.to_vec(),
            planners: PlannerKind::ALL.to_vec(),
            out: PathBuf::from(defaults::EVAL_OUT),
            rrt_iterations: defaults::RRT_ITERATIONS,
            body: None,
            llm: LlmConfig::default(),
        }
    }
}

/// What an evaluation produced.
pub struct EvalResult {
    /// Table 1 and 3 rows (vanilla and the first K).
    pub table1: Vec<Row>,
    /// The K-density rows (STPR only, every K).
    pub density: Vec<Row>,
    /// Every run's report.
    pub reports: Vec<PlanReport>,
    /// The three tables as markdown.
    pub markdown: String,
    /// The files written.
    pub written: Vec<PathBuf>,
}

/// One row of the tables: a scenario, a method and K over all runs.
#[derive(Serialize, Clone, Debug)]
pub struct Row {
    /// The scenario's name.
    pub scenario: String,
    /// "STPR-A*", "vanilla RRT*", ...
    pub method: String,
    /// Points per region (`None` for vanilla runs, which sample nothing).
    pub k: Option<usize>,
    /// Runs summarised.
    pub runs: u64,
    /// Runs that succeeded ([`crate::outcome::PlanOutcome::success`]).
    pub successes: u64,
    /// Mean seconds, every stage.
    pub mean_total_seconds: f64,
    /// Mean seconds of prompting.
    pub mean_prompting: f64,
    /// Mean seconds of sampling.
    pub mean_sampling: f64,
    /// Mean seconds of planning.
    pub mean_planning: f64,
    /// Mean seconds of certification.
    pub mean_certification: f64,
    /// Mean length of the returned paths (`None` when none was).
    pub mean_length: Option<f64>,
    /// Mean refinement rounds.
    pub mean_refinements: f64,
}

/// Planner, vanilla or not, and K (`None` for vanilla runs, which sample nothing).
type Config = (PlannerKind, bool, Option<usize>);

/// The bundled paper scenarios S1-S4 (`scenarios/s*.toml`), sorted.
pub fn default_scenarios() -> Vec<PathBuf> {
    let dir = crate::repo_path("scenarios");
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
        successes: reports.iter().filter(|r| r.status.success(r.expected)).count() as u64,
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

/// Runs every scenario x planner x (vanilla, each K) x seed, writes the tables, CSV,
/// JSON and one plot per scenario into `cfg.out`, and calls `progress` with a label
/// before each run (`total` runs in all).
pub fn run_eval(
    cfg: &EvalConfig,
    sandbox: &Sandbox,
    progress: &mut dyn FnMut(&str, u64),
) -> anyhow::Result<EvalResult> {
    let scenarios = if cfg.scenarios.is_empty() {
        default_scenarios()
    } else {
        cfg.scenarios.clone()
    };
    anyhow::ensure!(!scenarios.is_empty(), "no scenario files given or found");
    anyhow::ensure!(cfg.runs > 0, "at least one run is needed");
    let k_main = *cfg.k.first().ok_or_else(|| anyhow::anyhow!("at least one K is needed"))?;
    std::fs::create_dir_all(&cfg.out)?;
    let total = total_runs(cfg, scenarios.len());
    let mut table1 = Vec::new();
    let mut density = Vec::new();
    let mut all_reports = Vec::new();
    let mut written = Vec::new();
    for path in &scenarios {
        let mut by_config: Vec<(Config, Vec<PlanReport>)> = Vec::new();
        let mut first_run = None;
        for &planner in &cfg.planners {
            for vanilla_or_k in std::iter::once(None).chain(cfg.k.iter().map(|k| Some(*k))) {
                let mut reports = Vec::new();
                for seed in 0..cfg.runs {
                    let opts = PlanOptions {
                        planner,
                        k: vanilla_or_k.unwrap_or(k_main),
                        seed,
                        no_constraints: vanilla_or_k.is_none(),
                        rrt_iterations: cfg.rrt_iterations,
                        body: cfg.body,
                        ..Default::default()
                    };
                    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
                    progress(&format!("{stem} {}", planner.method(opts.no_constraints)), total);
                    let run = plan_scenario(path, &cfg.llm, &opts, sandbox)?;
                    reports.push(run.report.clone());
                    if seed == 0 && first_run.is_none() {
                        first_run = Some(run);
                    }
                }
                by_config.push(((planner, vanilla_or_k.is_none(), vanilla_or_k), reports));
            }
        }
        let scen_name = by_config[0].1[0].scenario.clone();
        for ((planner, vanilla, k), reports) in &by_config {
            let row = summarise(&scen_name, planner.method(*vanilla).into(), *k, reports);
            if *vanilla || *k == Some(k_main) {
                table1.push(row.clone());
            }
            if !*vanilla {
                density.push(row);
            }
            all_reports.extend(reports.iter().cloned());
        }
        if let Some(run) = first_run {
            written.extend(plot_scenario(&cfg.out, path, &run, &by_config, k_main)?);
        }
    }

    let md = markdown(&table1, &density, cfg.runs, k_main);
    let files = [
        ("tables.md", md.clone()),
        ("table1.csv", csv(&table1)),
        ("k_density.csv", csv(&density)),
        (
            "eval.json",
            serde_json::to_string_pretty(
                &serde_json::json!({"runs": cfg.runs, "k": cfg.k, "table1": table1, "k_density": density, "reports": all_reports}),
            )?,
        ),
    ];
    for (name, text) in files {
        let p = cfg.out.join(name);
        std::fs::write(&p, text)?;
        written.push(p);
    }
    Ok(EvalResult {
        table1,
        density,
        reports: all_reports,
        markdown: md,
        written,
    })
}

/// Runs an evaluation makes in all.
pub fn total_runs(cfg: &EvalConfig, scenarios: usize) -> u64 {
    scenarios as u64 * cfg.runs * (cfg.planners.len() * (1 + cfg.k.len())) as u64
}

/// The paper's figure: every method's first-seed path on one plot (PNG and SVG).
fn plot_scenario(
    out: &Path,
    path: &Path,
    run: &crate::pipeline::PlanRun,
    by_config: &[(Config, Vec<PlanReport>)],
    k_main: usize,
) -> anyhow::Result<Vec<PathBuf>> {
    let statics = export::static_cloud(&run.world, export::STATIC_POINTS_PER_OBJECT);
    let stpr_points: Vec<_> = by_config
        .iter()
        .find(|((_, v, k), _)| !*v && *k == Some(k_main))
        .map(|(_, r)| r[0].cloud_points.iter().flatten().copied().collect())
        .unwrap_or_default();
    let lines = by_config
        .iter()
        .filter(|((_, v, k), _)| *v || *k == Some(k_main))
        .map(|((p, v, _), r)| plot::PathLine {
            label: p.method(*v).into(),
            color: export::color_of(*p, *v),
            path: r[0].path.clone(),
        })
        .collect();
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scenario");
    let fig = export::figure_for(run, &statics, &stpr_points, lines);
    let mut written = Vec::new();
    for ext in ["png", "svg"] {
        let p = out.join(format!("{stem}.{ext}"));
        plot::draw(&fig, &p)?;
        written.push(p);
    }
    Ok(written)
}

fn fmt_len(r: &Row) -> String {
    match r.mean_length {
        Some(l) if r.successes == 0 => format!("{l:.2}†"),
        Some(l) => format!("{l:.2}"),
        None => "∞ (no path)".into(),
    }
}

/// Tables 1 and 3 and the K-density table as markdown.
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
