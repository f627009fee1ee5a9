//! Plans one scenario over and over in the certified mode, stage by stage, for a
//! profiler: `cargo run --release --example plan_hot -- scenarios/tb3_house_fireplace.toml 50 [stage]`
//! where stage is `all` (default), `sphere` (all, the sphere body), `world` (kept),
//! `world_cold` (read afresh), `generate`, `load`, `load_fresh` (generate and load in a
//! new sandbox) or `run`.
use std::path::Path;
use std::time::Instant;

use stpr::pipeline::{plan_scenario, PlanOptions, Sampling};
use stpr::scenario::Scenario;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "scenarios/tb3_house_fireplace.toml".into());
    let path = Path::new(&path);
    let runs: usize = args.next().map(|n| n.parse()).transpose()?.unwrap_or(50);
    let stage = args.next().unwrap_or_else(|| "all".into());
    let sandbox = stpr_runtime::Sandbox::new()?;
    let llm = stpr::llm::LlmConfig::default();
    let opts = PlanOptions {
        sampling: Sampling::Certified,
        ..Default::default()
    };
    let (scenario, world) = Scenario::load_with_world(path)?;
    let (results, transcript) =
        stpr::generate::generate_predicates(&scenario, &world, &llm, &sandbox)?;
    let generated: Vec<_> = results
        .into_iter()
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut times = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        match stage.as_str() {
            "world" => drop(Scenario::load_with_world(path)?),
            "world_cold" => {
                stpr_planner::world::forget_kept_worlds();
                drop(Scenario::load_with_world(path)?)
            }
            "generate" => drop(stpr::generate::generate_predicates(
                &scenario, &world, &llm, &sandbox,
            )?),
            "load" => drop(stpr::pipeline::regions::load_regions(&generated, &sandbox)?),
            "load_fresh" => {
                // Validation and loading in a new sandbox (made untimed): nothing kept.
                let fresh = stpr_runtime::Sandbox::new()?;
                fresh.warm_up()?;
                let t = Instant::now();
                drop(stpr::generate::generate_predicates(
                    &scenario, &world, &llm, &fresh,
                )?);
                drop(stpr::pipeline::regions::load_regions(&generated, &fresh)?);
                times.push(t.elapsed().as_secs_f64());
                continue;
            }
            "run" => {
                let mut regions = stpr::pipeline::regions::load_regions(&generated, &sandbox)?;
                let t = Instant::now();
                let r = stpr::pipeline::run(
                    &scenario,
                    &world,
                    &mut regions,
                    transcript.prompting_seconds,
                    &opts,
                );
                std::hint::black_box(&r);
                times.push(t.elapsed().as_secs_f64());
                continue;
            }
            "sphere" => drop(plan_scenario(
                path,
                &llm,
                &PlanOptions {
                    body: Some(stpr::scenario::BodyModel::Sphere),
                    ..opts.clone()
                },
                &sandbox,
            )?),
            _ => drop(plan_scenario(path, &llm, &opts, &sandbox)?),
        }
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    eprintln!(
        "{stage}: median {:.2} ms, min {:.2} ms over {runs} runs",
        1e3 * times[times.len() / 2],
        1e3 * times[0]
    );
    Ok(())
}
