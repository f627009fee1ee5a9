//! `stpr world` and `stpr movingai`: the planner's inputs, inspected from the CLI.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use stpr_planner::movingai::{self, GridMap};
use stpr_planner::world::{load_world, ModelPath};

use stpr::InputError;

#[derive(Args, Debug)]
pub struct WorldArgs {
    /// A Gazebo SDF world (or model) file.
    pub file: PathBuf,
    /// Where model:// URIs are looked up (repeatable; before $GAZEBO_MODEL_PATH).
    #[arg(long, value_name = "DIR")]
    pub model_path: Vec<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub fn world(args: &WorldArgs) -> anyhow::Result<ExitCode> {
    let mp = ModelPath::for_file(&args.file, &args.model_path);
    let w = load_world(&args.file, &mp).map_err(|e| InputError(e.to_string()))?;
    if args.json {
        let v = serde_json::json!({
            "world": w.name,
            "collisions": w.collisions.iter().map(|c| serde_json::json!({
                "name": c.name,
                "geometry": c.shape.kind(),
                "triangles": c.shape.triangle_count(),
                "aabb": c.aabb.bounds(),
            })).collect::<Vec<_>>(),
            "counts": {"box": w.count("box"), "cylinder": w.count("cylinder"), "sphere": w.count("sphere"), "mesh": w.count("mesh")},
            "bounds": w.bounds().map(|b| b.bounds()),
            "warnings": w.warnings,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{:<9} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}  name",
            "geometry", "triangles", "xmin", "xmax", "ymin", "ymax", "zmin", "zmax"
        );
        for c in &w.collisions {
            let b = c.aabb.bounds();
            println!(
                "{:<9} {:>9} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3}  {}",
                c.shape.kind(),
                c.shape
                    .triangle_count()
                    .map(|n| n.to_string())
                    .unwrap_or_else(|| "-".into()),
                b[0],
                b[1],
                b[2],
                b[3],
                b[4],
                b[5],
                c.name
            );
        }
        println!(
            "{}: {} collision elements ({} box, {} cylinder, {} sphere, {} mesh)",
            w.name,
            w.collisions.len(),
            w.count("box"),
            w.count("cylinder"),
            w.count("sphere"),
            w.count("mesh")
        );
        for m in &w.warnings {
            eprintln!("warning: {m}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Args, Debug)]
pub struct MovingAiArgs {
    pub map: PathBuf,
    pub scen: PathBuf,
    #[arg(long)]
    pub json: bool,
}

pub fn movingai(args: &MovingAiArgs) -> anyhow::Result<ExitCode> {
    let map = GridMap::load(&args.map).map_err(InputError)?;
    let problems = movingai::load_scenario(&args.scen).map_err(InputError)?;
    let solved = movingai::run(&map, &problems);
    let good = solved.iter().filter(|s| s.optimal).count();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({"problems": solved, "optimal": good, "total": solved.len()})
            )?
        );
    } else {
        for (i, s) in solved.iter().enumerate() {
            let p = &s.problem;
            println!(
                "{i:>5} ({},{}) -> ({},{})  length {}  optimal {:.5}  expanded {}  {}",
                p.start.0,
                p.start.1,
                p.goal.0,
                p.goal.1,
                s.length
                    .map(|l| format!("{l:.5}"))
                    .unwrap_or_else(|| "none".into()),
                p.optimal,
                s.expanded,
                if s.optimal { "ok" } else { "WRONG" }
            );
        }
        println!("{good}/{} optimal", solved.len());
    }
    Ok(if good == solved.len() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
