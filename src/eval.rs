//! `stpr eval`'s work: the paper's Table 1 (success, runtime, path length), Table 3
//! (runtime breakdown) and the K-density table, as markdown, CSV and JSON, with one
//! plot per scenario.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use stpr_runtime::Sandbox;

use crate::defaults;
use crate::export::{self, plot};
use crate::generate::{generate_predicates, Generated, Transcript};
use crate::llm::{LlmConfig, LlmKind};
use crate::pipeline::{
    self, plan_scenario, PlanMode, PlanOptions, PlanReport, PlanRun, PlannerKind, Sampling,
};
use crate::scenario::{BodyModel, Scenario};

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
    /// With a live LLM: compare these models (the paper's Table 2) instead of the
    /// tables of one model. Empty: `llm.model` alone.
    pub models: Vec<String>,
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
            models: vec![],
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
    /// With a live LLM: every run's request (model, seed, latency, tokens, outcome).
    pub runs: Vec<RunRecord>,
    /// With `models`: the model comparison, one row per model and scenario.
    pub models: Vec<ModelRow>,
}

/// One live run's generation: its own request (seed), never served from a cache.
#[derive(Serialize, Clone, Debug)]
pub struct RunRecord {
    /// The scenario's name.
    pub scenario: String,
    /// The model asked.
    pub model: String,
    /// The run index.
    pub run: u64,
    /// The seed sent (`--llm-seed` + run index; the run index alone by default).
    pub llm_seed: Option<u64>,
    /// Every constraint got a validated predicate.
    pub generated: bool,
    /// Why not, when not.
    pub error: Option<String>,
    /// Generation and validation, seconds.
    pub prompting_seconds: f64,
    /// The requests alone, seconds.
    pub llm_latency_seconds: f64,
    /// Tokens the server reported.
    pub prompt_tokens: u64,
    /// Tokens the server reported.
    pub completion_tokens: u64,
    /// Repair turns sent.
    pub repair_rounds: u32,
    /// The STPR run on these predicates (first planner, first K): its status, or
    /// `generation_failed`. In a model comparison only; `None` otherwise.
    pub outcome: Option<String>,
    /// The paper's success for that run (false when generation failed).
    pub success: bool,
    /// Every exchange.
    pub transcript: Transcript,
}

/// The model comparison: one model on one scenario over every run.
#[derive(Serialize, Clone, Debug)]
pub struct ModelRow {
    /// The model.
    pub model: String,
    /// The scenario's name.
    pub scenario: String,
    /// Runs (independent requests).
    pub runs: u64,
    /// Runs whose predicates all validated.
    pub generated: u64,
    /// Runs whose STPR run succeeded.
    pub successes: u64,
    /// Prompting seconds (generation and validation) per run: mean.
    pub prompting_mean: f64,
    /// Prompting seconds per run: sample standard deviation (0 for one run).
    pub prompting_sd: f64,
    /// Tokens per run (prompt + completion): mean.
    pub tokens_mean: f64,
    /// Repair rounds per run: mean.
    pub repair_rounds_mean: f64,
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
        successes: reports
            .iter()
            .filter(|r| r.status.success(r.expected))
            .count() as u64,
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
///
/// With replay (the default) every run replays the stored predicates. With a live LLM
/// every run index is its own request (seed = `--llm-seed` + run index, or the run
/// index; never from the reply cache), shared by every planner and K of that run, and
/// `runs.json` records each request; with `cfg.models` the model comparison is made
/// instead ([`compare_models`]).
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
    let k_main = *cfg
        .k
        .first()
        .ok_or_else(|| anyhow::anyhow!("at least one K is needed"))?;
    let live = cfg.llm.kind == LlmKind::Openai;
    if !cfg.models.is_empty() {
        anyhow::ensure!(
            live,
            "a model comparison asks a live LLM: add --llm openai (replay has one stored reply per conversation)"
        );
        return compare_models(cfg, &scenarios, sandbox, progress);
    }
    std::fs::create_dir_all(&cfg.out)?;
    let total = total_runs(cfg, scenarios.len());
    let mut table1 = Vec::new();
    let mut density = Vec::new();
    let mut all_reports = Vec::new();
    let mut written = Vec::new();
    let mut records = Vec::new();
    for path in &scenarios {
        // Live: one generation per run index, before any planning.
        let generations = if live {
            (0..cfg.runs)
                .map(|run| live_generate(path, &cfg.llm, &cfg.llm.model, run, sandbox))
                .collect::<anyhow::Result<Vec<_>>>()?
        } else {
            Vec::new()
        };
        let failed = generations.iter().filter(|g| g.generated.is_none()).count() as u64;
        records.extend(generations.iter().map(|g| g.record.clone()));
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
                        // The paper's tables: its sampled method.
                        sampling: Sampling::Random,
                        ..Default::default()
                    };
                    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
                    progress(
                        &format!("{stem} {}", planner.method(opts.no_constraints)),
                        total,
                    );
                    let run = run_seed(live, &generations, seed, path, &cfg.llm, &opts, sandbox)?;
                    let Some(run) = run else { continue };
                    reports.push(run.report.clone());
                    if seed == 0 && first_run.is_none() {
                        first_run = Some(run);
                    }
                }
                by_config.push(((planner, vanilla_or_k.is_none(), vanilla_or_k), reports));
            }
        }
        // Beside the paper's method: certified A* (cells decided by interval proofs).
        // It does not sample, so replayed predicates give one answer: one run.
        let mut certified = Vec::new();
        if cfg.planners.contains(&PlannerKind::Astar) {
            let runs = if live { cfg.runs } else { 1 };
            for seed in 0..runs {
                let opts = PlanOptions {
                    planner: PlannerKind::Astar,
                    seed,
                    body: cfg.body,
                    sampling: Sampling::Auto,
                    ..Default::default()
                };
                let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
                progress(&format!("{stem} {CERTIFIED_METHOD}"), total);
                let run = run_seed(live, &generations, seed, path, &cfg.llm, &opts, sandbox)?;
                if let Some(run) = run.filter(|r| r.report.mode == PlanMode::Certified) {
                    certified.push(run.report);
                }
            }
        }
        let scen_name = by_config
            .iter()
            .find_map(|(_, r)| r.first().map(|r| r.scenario.clone()))
            .or_else(|| records.last().map(|r| r.scenario.clone()))
            .unwrap_or_else(|| path.display().to_string());
        for ((planner, vanilla, k), reports) in &by_config {
            let mut row = summarise(&scen_name, planner.method(*vanilla).into(), *k, reports);
            // A run whose generation failed is a run without success.
            row.runs += failed;
            if *vanilla || *k == Some(k_main) {
                table1.push(row.clone());
            }
            if !*vanilla {
                density.push(row);
            }
            all_reports.extend(reports.iter().cloned());
        }
        let certified_first = certified.first().cloned();
        if !certified.is_empty() {
            table1.push(summarise(
                &scen_name,
                CERTIFIED_METHOD.into(),
                None,
                &certified,
            ));
            all_reports.extend(certified);
        }
        if let Some(run) = first_run {
            if by_config.iter().all(|(_, r)| !r.is_empty()) {
                let certified_path = certified_first
                    .as_ref()
                    .map(|r: &PlanReport| r.path.clone());
                written.extend(plot_scenario(
                    &cfg.out,
                    path,
                    &run,
                    &by_config,
                    k_main,
                    certified_path,
                )?);
            }
        }
    }

    let md = markdown(&table1, &density, cfg.runs, k_main);
    let mut files = vec![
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
    if live {
        files.push(("runs.json", serde_json::to_string_pretty(&records)?));
    }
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
        runs: records,
        models: vec![],
    })
}

/// One run of one configuration: on run index `seed`'s live generation (`None` when it
/// failed), or on the replayed predicates.
fn run_seed(
    live: bool,
    generations: &[LiveGeneration],
    seed: u64,
    path: &Path,
    llm: &crate::llm::LlmConfig,
    opts: &PlanOptions,
    sandbox: &Sandbox,
) -> anyhow::Result<Option<PlanRun>> {
    if !live {
        return Ok(Some(plan_scenario(path, llm, opts, sandbox)?));
    }
    let g = &generations[seed as usize];
    match g.generated.is_some() {
        true => Ok(Some(run_on(g, opts, sandbox)?)),
        false => Ok(None),
    }
}

/// One run index's predicates from a live LLM, and the record of asking.
struct LiveGeneration {
    scenario: Scenario,
    world: stpr_planner::world::World,
    /// `None` when some constraint got no validated predicate.
    generated: Option<Vec<Generated>>,
    record: RunRecord,
}

/// Asks `model` for the scenario's predicates as run `run`: its own seed, no cache,
/// nothing recorded into the replies file.
fn live_generate(
    path: &Path,
    llm: &LlmConfig,
    model: &str,
    run: u64,
    sandbox: &Sandbox,
) -> anyhow::Result<LiveGeneration> {
    let (scenario, world) = Scenario::load_with_world(path)?;
    let mut llm = llm.clone();
    llm.model = model.to_owned();
    llm.seed = Some(llm.seed.unwrap_or(0) + run);
    llm.cache = false; // a cached reply would be the same run again
    llm.record = false; // one replies file holds one reply per conversation
    let (results, transcript) = generate_predicates(&scenario, &world, &llm, sandbox)?;
    let error = results.iter().find_map(|r| r.as_ref().err().cloned());
    let generated = error
        .is_none()
        .then(|| results.into_iter().filter_map(Result::ok).collect());
    let record = RunRecord {
        scenario: scenario.name.clone(),
        model: model.to_owned(),
        run,
        llm_seed: llm.seed,
        generated: error.is_none(),
        error,
        prompting_seconds: transcript.prompting_seconds,
        llm_latency_seconds: transcript.llm_latency_seconds,
        prompt_tokens: transcript.prompt_tokens,
        completion_tokens: transcript.completion_tokens,
        repair_rounds: transcript.repair_rounds,
        outcome: None,
        success: false,
        transcript,
    };
    Ok(LiveGeneration {
        scenario,
        world,
        generated,
        record,
    })
}

/// The pipeline on one live generation's predicates.
fn run_on(g: &LiveGeneration, opts: &PlanOptions, sandbox: &Sandbox) -> anyhow::Result<PlanRun> {
    let generated = g.generated.clone().unwrap_or_default();
    let mut regions = pipeline::regions::load_regions(&generated, sandbox)?;
    let report = pipeline::run(
        &g.scenario,
        &g.world,
        &mut regions,
        g.record.prompting_seconds,
        opts,
    );
    Ok(PlanRun {
        scenario: g.scenario.clone(),
        world: g.world.clone(),
        report,
        generated,
        regions,
    })
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (mean, sd)
}

/// The paper's model comparison (Table 2, left): every model asked `cfg.runs` times
/// per scenario, each run its own request; each run's predicates planned once with the
/// first planner at the first K. Writes `models.md`, `models.csv`, `models.json` and
/// `runs.json` (every request's transcript).
pub fn compare_models(
    cfg: &EvalConfig,
    scenarios: &[PathBuf],
    sandbox: &Sandbox,
    progress: &mut dyn FnMut(&str, u64),
) -> anyhow::Result<EvalResult> {
    let planner = *cfg
        .planners
        .first()
        .ok_or_else(|| anyhow::anyhow!("at least one planner is needed"))?;
    let k = *cfg
        .k
        .first()
        .ok_or_else(|| anyhow::anyhow!("at least one K is needed"))?;
    std::fs::create_dir_all(&cfg.out)?;
    let total = (cfg.models.len() * scenarios.len()) as u64 * cfg.runs;
    let mut records = Vec::new();
    let mut rows = Vec::new();
    for model in &cfg.models {
        for path in scenarios {
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            let mut these = Vec::new();
            for run in 0..cfg.runs {
                progress(&format!("{model} {stem} run {run}"), total);
                let g = live_generate(path, &cfg.llm, model, run, sandbox)?;
                let mut rec = g.record.clone();
                if g.generated.is_some() {
                    let opts = PlanOptions {
                        planner,
                        k,
                        seed: run,
                        rrt_iterations: cfg.rrt_iterations,
                        body: cfg.body,
                        // The paper's tables: its sampled method.
                        sampling: Sampling::Random,
                        ..Default::default()
                    };
                    let r = run_on(&g, &opts, sandbox)?;
                    rec.outcome = Some(r.report.status.as_str().to_owned());
                    rec.success = r.report.success;
                } else {
                    rec.outcome = Some("generation_failed".into());
                }
                these.push(rec);
            }
            let prompting: Vec<f64> = these.iter().map(|r| r.prompting_seconds).collect();
            let (prompting_mean, prompting_sd) = mean_sd(&prompting);
            let n = these.len().max(1) as f64;
            rows.push(ModelRow {
                model: model.clone(),
                scenario: these
                    .first()
                    .map(|r| r.scenario.clone())
                    .unwrap_or_default(),
                runs: these.len() as u64,
                generated: these.iter().filter(|r| r.generated).count() as u64,
                successes: these.iter().filter(|r| r.success).count() as u64,
                prompting_mean,
                prompting_sd,
                tokens_mean: these
                    .iter()
                    .map(|r| (r.prompt_tokens + r.completion_tokens) as f64)
                    .sum::<f64>()
                    / n,
                repair_rounds_mean: these.iter().map(|r| r.repair_rounds as f64).sum::<f64>() / n,
            });
            records.extend(these);
        }
    }
    let md = models_markdown(&rows, &records, cfg.runs, planner.method(false), k);
    let mut written = Vec::new();
    for (name, text) in [
        ("models.md", md.clone()),
        ("models.csv", models_csv(&rows)),
        (
            "models.json",
            serde_json::to_string_pretty(
                &serde_json::json!({"runs": cfg.runs, "k": k, "planner": planner, "models": rows}),
            )?,
        ),
        ("runs.json", serde_json::to_string_pretty(&records)?),
    ] {
        let p = cfg.out.join(name);
        std::fs::write(&p, text)?;
        written.push(p);
    }
    Ok(EvalResult {
        table1: vec![],
        density: vec![],
        reports: vec![],
        markdown: md,
        written,
        runs: records,
        models: rows,
    })
}

/// The model comparison as markdown: per model and scenario, then per model.
pub fn models_markdown(
    rows: &[ModelRow],
    records: &[RunRecord],
    runs: u64,
    method: &str,
    k: usize,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Model comparison: predicates, success and prompting time, {runs} runs per scenario ({method}, K = {k})\n"
    );
    let _ = writeln!(
        s,
        "| model | scenario | predicates | success | prompting (s) | tokens | repair rounds |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- |");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {}/{} | {}/{} | {:.3} ± {:.3} | {:.0} | {:.2} |",
            r.model,
            r.scenario,
            r.generated,
            r.runs,
            r.successes,
            r.runs,
            r.prompting_mean,
            r.prompting_sd,
            r.tokens_mean,
            r.repair_rounds_mean
        );
    }
    let _ = writeln!(
        s,
        "\n### Prompting time per model (every scenario and run)\n"
    );
    let _ = writeln!(
        s,
        "| model | runs | success | prompting (s) | LLM latency (s) |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- |");
    let mut models: Vec<&str> = Vec::new();
    for r in rows {
        if !models.contains(&r.model.as_str()) {
            models.push(&r.model);
        }
    }
    for m in models {
        let these: Vec<&RunRecord> = records.iter().filter(|r| r.model == m).collect();
        let (pm, psd) = mean_sd(
            &these
                .iter()
                .map(|r| r.prompting_seconds)
                .collect::<Vec<_>>(),
        );
        let (lm, lsd) = mean_sd(
            &these
                .iter()
                .map(|r| r.llm_latency_seconds)
                .collect::<Vec<_>>(),
        );
        let _ = writeln!(
            s,
            "| {m} | {} | {}/{} | {pm:.3} ± {psd:.3} | {lm:.3} ± {lsd:.3} |",
            these.len(),
            these.iter().filter(|r| r.success).count(),
            these.len()
        );
    }
    s
}

fn models_csv(rows: &[ModelRow]) -> String {
    let mut s = String::from("model,scenario,runs,generated,successes,prompting_mean,prompting_sd,tokens_mean,repair_rounds_mean\n");
    for r in rows {
        let _ = writeln!(
            s,
            "\"{}\",\"{}\",{},{},{},{:.6},{:.6},{:.1},{:.3}",
            r.model,
            r.scenario,
            r.runs,
            r.generated,
            r.successes,
            r.prompting_mean,
            r.prompting_sd,
            r.tokens_mean,
            r.repair_rounds_mean
        );
    }
    s
}

/// Runs an evaluation makes in all.
pub fn total_runs(cfg: &EvalConfig, scenarios: usize) -> u64 {
    let certified = match cfg.planners.contains(&PlannerKind::Astar) {
        true if cfg.llm.kind == LlmKind::Openai => cfg.runs,
        true => 1,
        false => 0,
    };
    scenarios as u64 * (cfg.runs * (cfg.planners.len() * (1 + cfg.k.len())) as u64 + certified)
}

/// The method name of certified rows in the tables.
pub const CERTIFIED_METHOD: &str = "certified A*";

/// The paper's figure: every method's first-seed path on one plot (PNG and SVG).
fn plot_scenario(
    out: &Path,
    path: &Path,
    run: &crate::pipeline::PlanRun,
    by_config: &[(Config, Vec<PlanReport>)],
    k_main: usize,
    certified_path: Option<Vec<[f64; 3]>>,
) -> anyhow::Result<Vec<PathBuf>> {
    let statics = export::static_cloud(&run.world, export::STATIC_POINTS_PER_OBJECT);
    let stpr_points: Vec<_> = by_config
        .iter()
        .find(|((_, v, k), _)| !*v && *k == Some(k_main))
        .map(|(_, r)| r[0].cloud_points.iter().flatten().copied().collect())
        .unwrap_or_default();
    let mut lines: Vec<plot::PathLine> = by_config
        .iter()
        .filter(|((_, v, k), _)| *v || *k == Some(k_main))
        .map(|((p, v, _), r)| plot::PathLine {
            label: p.method(*v).into(),
            color: export::color_of(*p, *v),
            path: r[0].path.clone(),
        })
        .collect();
    // Beside the paper's methods, the certified path (its cells belong to another run:
    // the figure shows the clouds the sampled methods planned around).
    if let Some(path) = certified_path.filter(|p| !p.is_empty()) {
        lines.push(plot::PathLine {
            label: CERTIFIED_METHOD.into(),
            color: plot::CERTIFIED,
            path,
        });
    }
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
    for r in table1
        .iter()
        .filter(|r| r.method.starts_with("STPR") || r.method == CERTIFIED_METHOD)
    {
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
