//! Everything `stpr plan --out` writes for one run, and the plot of a run.

use std::path::Path;

use stpr_planner::geometry::Point;
use stpr_planner::region::{Region, ShapeRegion};
use stpr_planner::sampled_certificate::layers;
use stpr_planner::sampling::rejection_sample;
use stpr_planner::world::World;

use super::plot::{self, Figure, PathLine};
use super::{path_json, path_yaml, pcd, ply, Mask};
use crate::pipeline::{PlanMode, PlanRun, PlannerKind};

/// Points per static object in plots and PCD files (the planner uses exact shapes).
pub const STATIC_POINTS_PER_OBJECT: usize = 150;

/// Points on every static object, for plots and PCD files.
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

/// The paper's colour of a method.
pub fn color_of(planner: PlannerKind, vanilla: bool) -> plotters::style::RGBColor {
    match (planner, vanilla) {
        (PlannerKind::Astar, true) => plot::VANILLA_ASTAR,
        (PlannerKind::Rrtstar, true) => plot::VANILLA_RRT,
        (PlannerKind::Astar, false) => plot::STPR_ASTAR,
        (PlannerKind::Rrtstar, false) => plot::STPR_RRT,
    }
}

/// The line of a run's path in a plot: certified runs in their own colour, named so.
pub fn path_line(run: &PlanRun) -> PathLine {
    let r = &run.report;
    let certified = r.mode == PlanMode::Certified;
    PathLine {
        label: if certified {
            match r.planner {
                PlannerKind::Astar => "certified A*".into(),
                PlannerKind::Rrtstar => "certified RRT*".into(),
            }
        } else {
            r.method().into()
        },
        color: if certified {
            plot::CERTIFIED
        } else {
            color_of(r.planner, r.vanilla)
        },
        path: r.path.clone(),
    }
}

/// A figure of `run`'s scenario with the given clouds and paths, and in certified
/// mode its cells.
pub fn figure_for<'a>(
    run: &'a PlanRun,
    static_pts: &'a [Point],
    constraint_pts: &'a [Point],
    paths: Vec<PathLine>,
) -> Figure<'a> {
    let r = &run.report;
    Figure {
        title: run.scenario.name.clone(),
        bounds: r.bounds,
        static_points: static_pts,
        constraint_points: constraint_pts,
        paths,
        start: run.scenario.start,
        goal: run.scenario.goal,
        rooms: &run.scenario.rooms,
        cells: &r.cell_map,
        in_the_way: r
            .undecided
            .as_ref()
            .map(|u| u.mixed_cells.as_slice())
            .unwrap_or(&[]),
        shapes: run.world.collisions.iter().map(|c| c.aabb).collect(),
    }
}

/// Plots a run's own path over its clouds.
pub fn plot_run(run: &PlanRun, static_pts: &[Point], file: &Path) -> anyhow::Result<()> {
    let constraint_pts: Vec<Point> = run.report.cloud_points.iter().flatten().copied().collect();
    plot::draw(
        &figure_for(run, static_pts, &constraint_pts, vec![path_line(run)]),
        file,
    )
}

/// Writes report.json, the path (JSON, nav_msgs/Path YAML), the clouds (PCD, PLY),
/// the Nav2 keepout mask (the run's own predicates asked at every cell centre) and
/// the plot (PNG, SVG) into `dir`.
pub fn write_outputs(dir: &Path, run: &mut PlanRun, static_pts: &[Point]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    let r = &run.report;
    std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(r)?)?;
    if !r.path.is_empty() {
        std::fs::write(dir.join("path.json"), path_json(&r.path, r.length))?;
        std::fs::write(dir.join("path.yaml"), path_yaml(&r.path))?;
    }
    let constraint_pts: Vec<Point> = r.cloud_points.iter().flatten().copied().collect();
    std::fs::write(dir.join("static.pcd"), pcd(static_pts))?;
    std::fs::write(dir.join("static.ply"), ply(static_pts))?;
    std::fs::write(dir.join("constraints.pcd"), pcd(&constraint_pts))?;
    std::fs::write(dir.join("constraints.ply"), ply(&constraint_pts))?;
    let bounds = r.bounds;
    let (resolution, height) = (run.scenario.resolution, run.scenario.planning_height);
    let regions = &mut run.regions;
    // A cell is keepout when the body over its centre meets a forbidden point at any
    // of the heights the certificate checks.
    let heights = layers(&r.body, height);
    let mask = Mask::build(&bounds, resolution, height, &mut |pts: &[Point]| {
        let mut f = vec![false; pts.len()];
        for z in &heights {
            let at: Vec<Point> = pts.iter().map(|p| Point::new(p.x, p.y, *z)).collect();
            for reg in regions.iter_mut() {
                for (i, v) in reg.classify(&at).into_iter().enumerate() {
                    f[i] |= v;
                }
            }
        }
        f
    });
    mask.write(&dir.join("keepout.pgm"))?;
    plot_run(run, static_pts, &dir.join("plot.png"))?;
    plot_run(run, static_pts, &dir.join("plot.svg"))?;
    Ok(())
}
