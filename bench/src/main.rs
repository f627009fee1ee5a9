//! stpr's benchmarks, out of the product: `cargo run --release -p stpr-bench -- SUITE`.
//! Numbers are measured side by side in one run (this machine is noisy, so compare
//! the rows with each other rather than with numbers from another day).

mod certified;
mod planner;
mod tiers;
mod worlds;

use std::path::PathBuf;
use std::process::{Command, ExitCode};
use std::time::Instant;

use clap::{Parser, ValueEnum};
use stpr::points::uniform_in_box;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Suite {
    /// Sandbox throughput vs python3 vs native; fresh instances; CLI start to verdict.
    Sandbox,
    /// A* vs the pathfinding crate, kd-tree vs grid index, RRT* vs OMPL's RRT*.
    Planner,
    /// Sampling + planning + certification per scenario at K = 1000 (no LLM), beside
    /// the paper's Table 3.
    Scenarios,
    /// The Gazebo houses: meshes as boxes with the paper's sphere against triangles
    /// with the Waffle's cylinder.
    Worlds,
    /// The compiled tier vs the interpreted tier vs python3 vs native; compile times;
    /// with --eval, `stpr eval --runs 1` on each tier.
    Compiled,
    /// Certified planning vs the paper's pipeline in CPython (needs scipy): the
    /// TurtleBot3 house past a lit fireplace.
    Certified,
}

#[derive(Parser, Debug)]
#[command(
    name = "stpr-bench",
    about = "stpr's benchmarks (build the stpr binary first: cargo build --release)"
)]
pub struct BenchArgs {
    #[arg(value_enum, default_value = "sandbox")]
    suite: Suite,
    /// Points per throughput round.
    #[arg(long, default_value_t = 10_000)]
    points: usize,
    /// Rounds per measurement (the median is reported).
    #[arg(long, default_value_t = 7)]
    rounds: usize,
    /// `compiled` suite: also time `stpr eval --runs 1` on each tier (minutes).
    #[arg(long)]
    eval: bool,
    /// Start with a header naming the machine, the commit and the date, as a section of
    /// docs/benchmarks.md (the suites' tables are Markdown already).
    #[arg(long)]
    markdown: bool,
}

fn main() -> ExitCode {
    let args = BenchArgs::parse();
    if args.markdown {
        print!("{}", markdown_header(args.suite));
    }
    let result = match args.suite {
        Suite::Sandbox => sandbox(&args),
        Suite::Planner => planner::run(args.rounds),
        Suite::Scenarios => scenarios(args.rounds),
        Suite::Worlds => worlds::run(),
        Suite::Compiled => tiers::run(args.points, args.rounds, args.eval),
        Suite::Certified => certified::run(args.rounds),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stpr-bench: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn scenarios(rounds: usize) -> anyhow::Result<()> {
    use stpr::pipeline::{plan_scenario, PlanOptions, PlannerKind, Sampling};
    // The paper's Table 3, sampling + planning (STPR-A*, STPR-RRT*), seconds.
    let paper = [
        ("s1_camera", 0.13 + 1.20, 0.13 + 1.66),
        ("s2_hole", 0.05 + 0.59, 0.05 + 0.04),
        ("s3_raccoon", 0.03 + 1.11, 0.03 + 1.78),
        ("s4_fireplace", 0.98 + 0.90, 0.98 + 0.02),
    ];
    let sandbox = stpr_runtime::Sandbox::new()?;
    let llm = stpr::llm::LlmConfig::default();
    println!("stpr bench scenarios: sampling + planning + certification at K = 1000, median of {rounds} seeds (predicates from replay, prompting excluded)\n");
    println!("| scenario | outcome | STPR-A* | paper STPR-A* | STPR-RRT* (20,000 it.) | paper STPR-RRT* |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for (stem, paper_a, paper_r) in paper {
        let path = stpr::repo_path(&format!("scenarios/{stem}.toml"));
        let mut times = [Vec::new(), Vec::new()];
        let mut outcome = String::new();
        for (i, planner) in [PlannerKind::Astar, PlannerKind::Rrtstar]
            .into_iter()
            .enumerate()
        {
            for seed in 0..rounds.max(1) as u64 {
                let opts = PlanOptions {
                    planner,
                    k: 1000,
                    seed,
                    sampling: Sampling::Random,
                    ..Default::default()
                };
                let ran = plan_scenario(&path, &llm, &opts, &sandbox)?;
                let t = &ran.report.timings;
                times[i].push(t.sampling + t.planning + t.certification);
                if i == 0 {
                    outcome = ran.report.status.to_string();
                }
            }
        }
        let [a, r] = times;
        println!(
            "| {stem} | {outcome} | {:.3} s | {paper_a:.2} s | {:.3} s | {paper_r:.2} s |",
            median(a),
            median(r)
        );
    }
    Ok(())
}

/// The header of a benchmarks.md section: what ran, where, on which commit, when.
fn markdown_header(suite: Suite) -> String {
    let run = |cmd: &str, args: &[&str]| {
        Command::new(cmd)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
            .unwrap_or_else(|| "unknown".into())
    };
    let name = format!("{suite:?}").to_lowercase();
    let args = std::env::args().skip(1).collect::<Vec<_>>().join(" ");
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let mem_gib = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            m.lines()
                .find(|l| l.starts_with("MemTotal:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or("?".into(), |kb| format!("{:.0}", kb / (1024.0 * 1024.0)));
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let commit = run("git", &["rev-parse", "--short", "HEAD"]);
    let dirty = if run("git", &["status", "--porcelain", "--untracked-files=no"]).is_empty() {
        ""
    } else {
        " (with uncommitted changes)"
    };
    let date = run("date", &["-u", "+%Y-%m-%d %H:%M UTC"]);
    format!(
        "## `stpr-bench {name}`\n\n\
         Machine: {cores} cores, {mem_gib} GiB, {cpu}. Commit `{commit}`{dirty}. {date}.\n\
         Regenerate: `cargo run --release -p stpr-bench -- {args}`.\n\n"
    )
}

fn fireplace_path() -> PathBuf {
    stpr::repo_path("examples/predicates/fireplace.py")
}

/// The `stpr` binary beside this one (both in the same cargo target directory).
fn stpr_exe() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe()?.with_file_name("stpr");
    anyhow::ensure!(
        exe.exists(),
        "{} is missing: build it first (cargo build --release)",
        exe.display()
    );
    Ok(exe)
}

/// The fireplace predicate written natively, for the floor of the comparison.
fn fireplace_native(x: f64, y: f64, z: f64) -> bool {
    let (fx, fy, fz) = (0.5, 1.10, 0.0);
    let (h0, alpha, h_safe, d_safe) = (1000.0, 0.5, 50.0, 0.5);
    let d = ((x - fx) * (x - fx) + (y - fy) * (y - fy) + (z - fz) * (z - fz)).sqrt();
    h0 * (-alpha * d).exp() > h_safe || d < d_safe
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn sandbox(args: &BenchArgs) -> anyhow::Result<()> {
    let source = std::fs::read_to_string(fireplace_path())?;
    let t = Instant::now();
    let sb = stpr_runtime::Sandbox::new()?;
    let setup = t.elapsed();
    let origin = sb.origin().clone();
    // The interpreted tier (RustPython) here; `stpr-bench compiled` compares the tiers.
    let interpreted = stpr_runtime::Tier::Interpreted;
    let mut p = sb
        .load_with_tier(&source, None, interpreted)
        .map_err(|r| anyhow::anyhow!("{r}"))?;
    let b = p.info().bbox.expect("fireplace declares a box");
    let pts = uniform_in_box(&b, args.points, 1);

    // Sandboxed throughput, fuel metering and epoch deadline on (the only mode).
    let mut wasm_ns = Vec::new();
    let mut verdicts = Vec::new();
    for _ in 0..args.rounds {
        let t = Instant::now();
        let e = p.evaluate(&pts);
        wasm_ns.push(t.elapsed().as_nanos() as f64 / pts.len() as f64);
        verdicts = e.verdicts;
    }
    let audit = p.audit();

    // Native closure.
    let mut native_ns = Vec::new();
    let mut native_forbidden = 0;
    for _ in 0..args.rounds {
        let t = Instant::now();
        native_forbidden = pts
            .iter()
            .filter(|q| std::hint::black_box(fireplace_native(q[0], q[1], q[2])))
            .count();
        native_ns.push(t.elapsed().as_nanos() as f64 / pts.len() as f64);
    }
    let wasm_forbidden = verdicts
        .iter()
        .filter(|v| **v == stpr_runtime::Verdict::Forbidden)
        .count();
    anyhow::ensure!(
        native_forbidden == wasm_forbidden,
        "native and sandboxed answers differ ({native_forbidden} vs {wasm_forbidden})"
    );

    // The same file under the machine's python3, no sandbox.
    let python = python_ns_per_point(&pts, args.rounds);

    // Fresh instances (engine and module warm).
    let mut bare = Vec::new();
    let mut loaded = Vec::new();
    for _ in 0..50 {
        bare.push(sb.time_fresh_instance()?.as_secs_f64() * 1e6);
        let t = Instant::now();
        let q = sb
            .load_with_tier(&source, None, interpreted)
            .map_err(|r| anyhow::anyhow!("{r}"))?;
        std::hint::black_box(q.info());
        loaded.push(t.elapsed().as_secs_f64() * 1e6);
    }

    // CLI start to first verdict, module cached.
    let exe = stpr_exe()?;
    let mut cli = Vec::new();
    for _ in 0..10 {
        let t = Instant::now();
        let out = Command::new(&exe)
            .args(["audit", "--points", "1", "--json"])
            .arg(fireplace_path())
            .output()?;
        anyhow::ensure!(
            out.status.success(),
            "stpr audit failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        cli.push(t.elapsed().as_secs_f64() * 1e3);
    }

    let w = median(wasm_ns.clone());
    let n = median(native_ns);
    println!(
        "stpr bench sandbox ({} points, median of {} rounds)\n",
        pts.len(),
        args.rounds
    );
    println!("| measurement | value | ratio |");
    println!("| --- | --- | --- |");
    println!("| native Rust closure | {n:.1} ns/point | 1x |");
    match &python {
        Ok(py) => println!(
            "| python3 (CPython, no sandbox) | {py:.0} ns/point | {:.0}x native |",
            py / n
        ),
        Err(e) => println!("| python3 (CPython, no sandbox) | not measured: {e} | |"),
    }
    println!(
        "| stpr sandbox, interpreted tier (RustPython in wasm, fuel + deadline) | {w:.0} ns/point | {:.0}x native |",
        w / n
    );
    if let Ok(py) = &python {
        println!("| sandbox vs python3 | | {:.2}x |", w / py);
    }
    println!(
        "| fuel per point | p50 {} / p99 {} | |",
        audit.fuel.p50, audit.fuel.p99
    );
    println!(
        "| fresh instance (instantiate only) | {:.0} us | |",
        median(bare)
    );
    println!(
        "| fresh predicate, interpreted (instantiate + load fireplace.py) | {:.0} us | |",
        median(loaded)
    );
    println!(
        "| sandbox set-up in this process ({}) | {:.1} ms | |",
        describe(&origin),
        setup.as_secs_f64() * 1e3
    );
    println!(
        "| CLI start to first verdict (`stpr audit --points 1`, cached) | {:.1} ms | |",
        median(cli)
    );
    Ok(())
}

fn describe(o: &stpr_runtime::ModuleOrigin) -> &'static str {
    match o {
        stpr_runtime::ModuleOrigin::Cached(_) => "from cache",
        stpr_runtime::ModuleOrigin::Compiled => "compiled: no cache yet",
    }
}

fn python_ns_per_point(pts: &[[f64; 3]], rounds: usize) -> anyhow::Result<f64> {
    python_ns_per_point_of(
        &fireplace_path(),
        "is_in_constraints_fireplace",
        pts,
        rounds,
    )
}

/// CPython's plain loop over `pts` calling `func` of `file`, ns per point (median).
fn python_ns_per_point_of(
    file: &std::path::Path,
    func: &str,
    pts: &[[f64; 3]],
    rounds: usize,
) -> anyhow::Result<f64> {
    let dir = std::env::temp_dir().join(format!("stpr-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let csv: String = pts
        .iter()
        .map(|p| format!("{},{},{}\n", p[0], p[1], p[2]))
        .collect();
    std::fs::write(dir.join("points.csv"), csv)?;
    let script = format!(
        r#"
import time
src = open({src:?}).read()
g = {{}}
exec(src, g)
f = g[{func:?}]
pts = [tuple(map(float, l.split(','))) for l in open({pts:?})]
best = []
for _ in range({rounds}):
    t = time.perf_counter()
    n = 0
    for (x, y, z) in pts:
        if f(x, y, z):
            n += 1
    best.append((time.perf_counter() - t) / len(pts) * 1e9)
best.sort()
print(best[len(best) // 2])
"#,
        src = file.display().to_string(),
        pts = dir.join("points.csv").display().to_string(),
    );
    let out = Command::new("python3").arg("-c").arg(script).output();
    let _ = std::fs::remove_dir_all(&dir);
    let out = out.map_err(|e| anyhow::anyhow!("python3 did not start: {e}"))?;
    anyhow::ensure!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(String::from_utf8_lossy(&out.stdout).trim().parse::<f64>()?)
}
