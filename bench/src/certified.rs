//! `stpr-bench certified`: the certified mode end to end against the paper's pipeline
//! in CPython (bench/python/paper_pipeline.py: exec'd predicate, K rejection samples
//! per constraint, scipy cKDTree, heapq A*), side by side in one run, on the
//! TurtleBot3 house past a lit fireplace; then S1-S4 in the certified mode.
//!
//! "End to end, excluding the LLM": for stpr, everything `plan_scenario` does with
//! replayed replies (reading the scenario and world, validating the predicates in the
//! sandbox, loading and compiling them, the quadtree with its interval box queries,
//! the certificate), the sandbox itself made once before. The rows after the first
//! round find the world and the predicate's load kept in the process (as `stpr eval`
//! or a planning service would); the "predicate loaded afresh" row keeps the world but
//! not the load (a new sandbox: the predicate is validated, lowered and compiled again,
//! as CPython's exec is timed with its ready point cloud); the cold row is each round's
//! first plan with neither (a new sandbox, the kept worlds forgotten). For CPython, its exec,
//! sampling, tree and A*, timed inside the script (interpreter start-up and imports
//! are not counted against it, and it gets the static world as a ready point cloud).

use std::process::Command;
use std::time::Instant;

use stpr::pipeline::{plan_scenario, PlanMode, PlanOptions, Sampling};
use stpr::scenario::{BodyModel, Scenario};
use stpr_planner::geometry::Point;

use crate::median;

/// Spacing of the static objects' point cloud handed to the CPython pipeline (metres):
/// solid cells of a grid at the planning height, so no wall leaks at radius 0.2 m.
const STATIC_GRID: f64 = 0.025;

pub fn run(rounds: usize) -> anyhow::Result<()> {
    let sandbox = stpr_runtime::Sandbox::new()?;
    let llm = stpr::llm::LlmConfig::default();
    let rounds = rounds.max(1);

    // TurtleBot3 house past a lit fireplace (R 0.2 m, 5 cm lattice).
    let path = stpr::repo_path("scenarios/tb3_house_fireplace.toml");
    let (scenario, world) = Scenario::load_with_world(&path)?;
    let input = paper_input(&scenario, &world, &path)?;
    let input_file =
        std::env::temp_dir().join(format!("stpr-bench-paper-{}.json", std::process::id()));
    std::fs::write(&input_file, serde_json::to_string(&input)?)?;

    println!(
        "### TurtleBot3 house past a lit fireplace (R 0.2 m, 5 cm), {rounds} rounds, medians\n"
    );
    println!("| pipeline | outcome | proof | path length | end to end |");
    println!("| --- | --- | --- | --- | --- |");
    let mut python = Vec::new();
    let mut py_out = serde_json::Value::Null;
    let mut stpr_times = [Vec::new(), Vec::new()];
    let mut stpr_rows = [String::new(), String::new()];
    let mut cold_times = Vec::new();
    let mut fresh_load_times = Vec::new();
    for _ in 0..rounds {
        // Interleaved, so both see the same machine load.
        let o = Command::new("python3")
            .arg(stpr::repo_path("bench/python/paper_pipeline.py"))
            .arg(&input_file)
            .output()?;
        anyhow::ensure!(
            o.status.success(),
            "the CPython pipeline failed (it needs numpy and scipy: pip install scipy): {}",
            String::from_utf8_lossy(&o.stderr)
        );
        py_out = serde_json::from_slice(&o.stdout)?;
        python.push(py_out["total"].as_f64().unwrap_or(f64::NAN));
        // Cold: the first plan of a process (a new sandbox, made untimed; no kept world
        // or load), as a one-shot `stpr plan` does after its sandbox start-up.
        {
            stpr_planner::world::forget_kept_worlds();
            let fresh = stpr_runtime::Sandbox::new()?;
            let opts = PlanOptions {
                sampling: Sampling::Certified,
                body: Some(BodyModel::Cylinder),
                ..Default::default()
            };
            let t = Instant::now();
            let ran = plan_scenario(&path, &llm, &opts, &fresh)?;
            cold_times.push(t.elapsed().as_secs_f64());
            anyhow::ensure!(ran.report.mode == PlanMode::Certified, "not certified");
            // The world is kept now (the plan above read it); the load is not.
            let fresh = stpr_runtime::Sandbox::new()?;
            fresh.warm_up()?;
            let t = Instant::now();
            let ran = plan_scenario(&path, &llm, &opts, &fresh)?;
            fresh_load_times.push(t.elapsed().as_secs_f64());
            anyhow::ensure!(ran.report.mode == PlanMode::Certified, "not certified");
        }
        for (i, body) in [BodyModel::Sphere, BodyModel::Cylinder]
            .into_iter()
            .enumerate()
        {
            let opts = PlanOptions {
                sampling: Sampling::Certified,
                body: Some(body),
                ..Default::default()
            };
            let t = Instant::now();
            let ran = plan_scenario(&path, &llm, &opts, &sandbox)?;
            stpr_times[i].push(t.elapsed().as_secs_f64());
            let r = &ran.report;
            anyhow::ensure!(r.mode == PlanMode::Certified, "not certified");
            stpr_rows[i] = format!(
                "| stpr certified A*, {} | {} | {} | {} |",
                if body == BodyModel::Sphere {
                    "sphere"
                } else {
                    "cylinder"
                },
                r.status,
                r.proof,
                r.length.map(|l| format!("{l:.2} m")).unwrap_or("-".into())
            );
        }
    }
    let py = median(python);
    println!(
        "| CPython, paper (K = {}, {} static points, sphere) | {} | no | {} | {:.3} s |",
        input["k"],
        input["static_points"]
            .as_array()
            .map(|a| a.len())
            .unwrap_or(0),
        py_out["status"].as_str().unwrap_or("?"),
        py_out["length"]
            .as_f64()
            .map(|l| format!("{l:.2} m"))
            .unwrap_or("-".into()),
        py
    );
    for (row, times) in stpr_rows.iter().zip(stpr_times) {
        let t = median(times);
        println!("{row} {t:.4} s ({:.0}x faster) |", py / t);
    }
    let fresh_load = median(fresh_load_times);
    println!(
        "| stpr certified A*, cylinder, world kept, predicate loaded afresh | | | | {fresh_load:.4} s ({:.0}x faster) |",
        py / fresh_load
    );
    let cold = median(cold_times);
    println!(
        "| stpr certified A*, cylinder, cold (first plan in the process) | | | | {cold:.4} s ({:.0}x faster) |",
        py / cold
    );
    println!("\nCPython stages (last round): {py_out}");
    let _ = std::fs::remove_file(&input_file);

    println!("\n### S1-S4 and the TurtleBot3 scenarios, certified A* (cylinder), {rounds} rounds, medians\n");
    println!("| scenario | outcome | proof | cells | box queries | planning + certificate | end to end |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for stem in [
        "s1_camera",
        "s2_hole",
        "s3_raccoon",
        "s4_fireplace",
        "tb3_house_wet_floor",
        "tb3_house_fireplace",
        "aws_house_carpet",
    ] {
        let path = stpr::repo_path(&format!("scenarios/{stem}.toml"));
        let opts = PlanOptions {
            sampling: Sampling::Certified,
            ..Default::default()
        };
        let mut inner = Vec::new();
        let mut outer = Vec::new();
        let mut row = String::new();
        for _ in 0..rounds {
            let t = Instant::now();
            let ran = plan_scenario(&path, &llm, &opts, &sandbox)?;
            let r = &ran.report;
            outer.push(t.elapsed().as_secs_f64());
            inner.push(r.timings.planning + r.timings.certification);
            let cells = r.cells.as_ref();
            row = format!(
                "| {stem} | {} | {} | {} | {} |",
                r.status,
                r.proof,
                cells.map(|c| c.cells).unwrap_or(0),
                cells.map(|c| c.box_queries).unwrap_or(0)
            );
        }
        println!(
            "{row} {:.1} ms | {:.1} ms |",
            1e3 * median(inner),
            1e3 * median(outer)
        );
    }
    Ok(())
}

/// The CPython pipeline's input: the replayed predicate, the paper's K, and the static
/// world as the paper gives it (a point cloud): the solid cells of a grid.
fn paper_input(
    s: &Scenario,
    world: &stpr_planner::world::World,
    path: &std::path::Path,
) -> anyhow::Result<serde_json::Value> {
    let replies: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        path.with_extension("replies.json"),
    )?)?;
    let mut predicates = Vec::new();
    for reply in replies["replies"]
        .as_object()
        .into_iter()
        .flat_map(|m| m.values())
    {
        let content = reply["content"].as_str().unwrap_or_default();
        let source = content
            .trim()
            .trim_start_matches("```python")
            .trim_end_matches("```")
            .to_string();
        let object = reply["object"].as_str().unwrap_or_default().to_string();
        // The box the predicate declares, as the paper samples in it.
        let sb = stpr_runtime::Sandbox::new()?;
        let p = sb
            .load(&source, Some(&object))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let bbox = p.info().bbox.ok_or_else(|| anyhow::anyhow!("no bbox"))?;
        predicates.push(serde_json::json!({"source": source, "object": object, "bbox": bbox}));
    }
    let b = world
        .bounds()
        .ok_or_else(|| anyhow::anyhow!("an empty world"))?;
    let h = s.planning_height;
    let mut statics = Vec::new();
    let (nx, ny) = (
        ((b.max.x - b.min.x) / STATIC_GRID).ceil() as usize,
        ((b.max.y - b.min.y) / STATIC_GRID).ceil() as usize,
    );
    for i in 0..=nx {
        for j in 0..=ny {
            let p = Point::new(
                b.min.x + i as f64 * STATIC_GRID,
                b.min.y + j as f64 * STATIC_GRID,
                h,
            );
            // Within half a cell of a solid: the cell's point stands for it.
            if world
                .collisions
                .iter()
                .any(|c| c.shape.distance(&p) <= STATIC_GRID * 0.5)
            {
                statics.push([p.x, p.y, p.z]);
            }
        }
    }
    Ok(serde_json::json!({
        "predicates": predicates,
        "k": stpr::defaults::K,
        "seed": 0,
        "start": s.start,
        "goal": s.goal,
        "radius": s.robot_radius,
        "resolution": s.resolution,
        "height": h,
        "goal_tolerance": s.goal_tolerance,
        "bounds": [b.min.x, b.max.x, b.min.y, b.max.y],
        "static_points": statics,
    }))
}
