//! `stpr plan`: the whole pipeline for one scenario.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use stpr_planner::geometry::{Aabb, Point};
use stpr_planner::region::Region;
use stpr_planner::region::ShapeRegion;
use stpr_planner::sampling::rejection_sample;
use stpr_planner::world::World;

use crate::export;
use crate::generate_cmd::{generate_predicates, load_scenario_world, LlmArgs};
use crate::pipeline::{self, PlanOptions, PlanReport, PlannerKind};
use crate::plot;
use crate::scenario::Scenario;

#[derive(Args, Debug)]
pub struct PlanArgs {
    pub scenario: PathBuf,
    #[arg(long, value_enum, default_value = "astar")]
    pub planner: PlannerKind,
    /// Points sampled per constraint region (the paper's K).
    #[arg(long, default_value_t = 1000)]
    pub k: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The paper's vanilla baseline: ignore the constraints when planning (the path is
    /// still certified against them).
    #[arg(long)]
    pub no_constraints: bool,
    /// Sample constraints on a lattice of this spacing (m) instead of K random points;
    /// the clearance check adds its covering radius.
    #[arg(long, value_name = "SPACING")]
    pub lattice: Option<f64>,
    /// RRT*'s iteration budget (it returns its best path when the budget is spent).
    #[arg(long, default_value_t = 20_000)]
    pub rrt_iterations: usize,
    #[command(flatten)]
    pub llm: LlmArgs,
    #[arg(long)]
    pub json: bool,
    /// Top-down plot (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Write the path (JSON, nav_msgs/Path YAML), the Nav2 keepout mask, the clouds
    /// (PCD, PLY), the plot and report.json here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Exit codes: 0 a certified path; 3 no valid path (infeasible, invalid start or goal,
/// timeout); 4 a path that fails its certificate (only the vanilla baseline can end so);
/// 1 errors (a predicate could not be generated); 2 usage.
pub fn exit_code(r: &PlanReport) -> ExitCode {
    match r.status.as_str() {
        "found" if r.certificate.as_ref().is_some_and(|c| c.ok) => ExitCode::SUCCESS,
        "found" => ExitCode::from(4),
        "error" => ExitCode::from(1),
        _ => ExitCode::from(3),
    }
}

/// Points on every static object, for plots and PCD files (the planner itself uses the
/// exact shapes).
pub fn static_cloud(world: &World, per_object: usize) -> Vec<Point> {
    let mut pts = Vec::new();
    for (i, c) in world.collisions.iter().enumerate() {
        let mut region = ShapeRegion {
            name: c.name.clone(),
            shape: c.shape.clone(),
        };
        pts.extend(
            rejection_sample(&mut region, &c.aabb, per_object, 50 * per_object, i as u64).points,
        );
    }
    pts
}

pub struct Ran {
    pub scenario: Scenario,
    pub world: World,
    pub report: PlanReport,
    /// The validated predicates the run used.
    pub generated: Vec<crate::generate::Generated>,
}

/// Generates the predicates (replay by default) and runs the pipeline.
pub fn plan_scenario(
    path: &std::path::Path,
    llm: &LlmArgs,
    opts: &PlanOptions,
    sandbox: &stpr_runtime::Sandbox,
) -> anyhow::Result<Ran> {
    let (s, world) = load_scenario_world(path)?;
    let (generated, transcript) = generate_predicates(&s, &world, llm, sandbox)?;
    let mut ok = Vec::new();
    for g in generated {
        match g {
            Ok(g) => ok.push(g),
            Err(e) => anyhow::bail!("{}: constraint generation failed: {e}", path.display()),
        }
    }
    let report = pipeline::run(&s, &world, &ok, transcript.prompting_seconds, sandbox, opts)?;
    Ok(Ran {
        scenario: s,
        world,
        report,
        generated: ok,
    })
}

pub fn color_of(planner: PlannerKind, vanilla: bool) -> (plotters::style::RGBColor, &'static str) {
    match (planner, vanilla) {
        (PlannerKind::Astar, true) => (plot::VANILLA_ASTAR, "vanilla A*"),
        (PlannerKind::Rrtstar, true) => (plot::VANILLA_RRT, "vanilla RRT*"),
        (PlannerKind::Astar, false) => (plot::STPR_ASTAR, "STPR-A*"),
        (PlannerKind::Rrtstar, false) => (plot::STPR_RRT, "STPR-RRT*"),
    }
}

pub fn figure_for<'a>(
    ran: &'a Ran,
    static_pts: &'a [Point],
    constraint_pts: &'a [Point],
    paths: Vec<plot::PathLine>,
) -> plot::Figure<'a> {
    plot::Figure {
        title: ran.scenario.name.clone(),
        bounds: ran.report.bounds.unwrap(),
        static_points: static_pts,
        constraint_points: constraint_pts,
        paths,
        start: ran.scenario.start,
        goal: ran.scenario.goal,
        rooms: &ran.scenario.rooms,
    }
}

pub fn run(args: &PlanArgs) -> anyhow::Result<ExitCode> {
    let sandbox = stpr_runtime::Sandbox::new()?;
    if let Some(s) = args.lattice {
        if !(s > 0.0 && s.is_finite()) {
            return Err(crate::UsageError(format!(
                "--lattice must be a positive spacing in metres, got {s}"
            ))
            .into());
        }
    }
    let opts = PlanOptions {
        planner: args.planner,
        k: args.k,
        seed: args.seed,
        no_constraints: args.no_constraints,
        lattice: args.lattice,
        rrt_iterations: args.rrt_iterations,
        ..Default::default()
    };
    let ran = match plan_scenario(&args.scenario, &args.llm, &opts, &sandbox) {
        Ok(r) => r,
        Err(e) if e.downcast_ref::<crate::UsageError>().is_some() => return Err(e),
        Err(e) => {
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(
                        &serde_json::json!({"status": "error", "message": format!("{e:#}")})
                    )?
                );
                return Ok(ExitCode::from(1));
            }
            return Err(e);
        }
    };
    let r = &ran.report;
    let needs_clouds = args.plot.is_some() || args.out.is_some();
    let static_pts = if needs_clouds {
        static_cloud(&ran.world, 150)
    } else {
        vec![]
    };
    let constraint_pts: Vec<Point> = r.cloud_points.iter().flatten().copied().collect();
    let (color, label) = color_of(r.planner, r.vanilla);
    let line = || {
        vec![plot::PathLine {
            label: label.into(),
            color,
            path: r.path.clone(),
        }]
    };
    if let Some(p) = &args.plot {
        plot::draw(&figure_for(&ran, &static_pts, &constraint_pts, line()), p)?;
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)?;
        std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(r)?)?;
        if !r.path.is_empty() {
            std::fs::write(dir.join("path.json"), export::path_json(&r.path, r.length))?;
            std::fs::write(dir.join("path.yaml"), export::path_yaml(&r.path))?;
        }
        std::fs::write(dir.join("static.pcd"), export::pcd(&static_pts))?;
        std::fs::write(dir.join("static.ply"), export::ply(&static_pts))?;
        std::fs::write(dir.join("constraints.pcd"), export::pcd(&constraint_pts))?;
        std::fs::write(dir.join("constraints.ply"), export::ply(&constraint_pts))?;
        // The keepout mask from the exact predicates at every cell centre.
        let mut regions = Vec::new();
        for g in &ran.generated {
            let predicate = sandbox
                .load(&g.source, Some(&g.object))
                .map_err(|e| anyhow::anyhow!("{}: {e}", g.object))?;
            regions.push(pipeline::SandboxRegion {
                name: g.object.clone(),
                predicate,
                bbox: Aabb::from_bounds(g.bbox),
            });
        }
        let mask = export::Mask::build(
            &r.bounds.unwrap(),
            ran.scenario.resolution,
            ran.scenario.planning_height,
            &mut |pts: &[Point]| {
                let mut f = vec![false; pts.len()];
                for reg in regions.iter_mut() {
                    for (i, v) in reg.classify(pts).into_iter().enumerate() {
                        f[i] |= v;
                    }
                }
                f
            },
        );
        mask.write(&dir.join("keepout.pgm"))?;
        plot::draw(
            &figure_for(&ran, &static_pts, &constraint_pts, line()),
            &dir.join("plot.png"),
        )?;
        plot::draw(
            &figure_for(&ran, &static_pts, &constraint_pts, line()),
            &dir.join("plot.svg"),
        )?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(r)?);
    } else {
        println!(
            "{} — {} ({}{})",
            r.scenario,
            r.status,
            if r.vanilla { "vanilla " } else { "STPR-" },
            if r.planner == PlannerKind::Astar {
                "A*"
            } else {
                "RRT*"
            }
        );
        if let Some(l) = r.length {
            println!("  path: {} points, {:.2} m", r.path.len(), l);
        }
        if let Some(c) = &r.certificate {
            println!(
                "  certificate: {} ({} points checked, {} violations)",
                if c.ok { "ok" } else { "FAILED" },
                c.checked_points,
                c.violations.len()
            );
        }
        if let Some(m) = &r.message {
            println!("  {m}");
        }
        for w in &r.warnings {
            println!("  warning: {w}");
        }
        println!(
            "  clouds: {}; refinements {}; expected {:?}: {}",
            r.clouds
                .iter()
                .map(|c| format!("{} {} pts", c.object, c.points))
                .collect::<Vec<_>>()
                .join(", "),
            r.refinements,
            r.expected,
            if r.success { "success" } else { "failure" }
        );
        let t = &r.timings;
        println!("  time: prompting {:.3} s, sampling {:.3} s, planning {:.3} s, certification {:.3} s, total {:.3} s", t.prompting, t.sampling, t.planning, t.certification, t.total);
    }
    Ok(exit_code(r))
}
