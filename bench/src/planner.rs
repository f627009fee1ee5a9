//! `stpr bench planner`: the planner's pieces against outside references, side by side.

use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use stpr_planner::geometry::{pose_xyz_rpy, Aabb, Point, Vector};
use stpr_planner::index::{GridIndex, KdIndex, ObstacleIndex};
use stpr_planner::movingai::{load_scenario, GridMap};
use stpr_planner::rrtstar::{self, RrtProblem, RrtStarConfig};
use stpr_planner::sampling::{rng, uniform_in_box, LatticeSampler};
use stpr_planner::shape::Shape;
use stpr_planner::validity::ClearanceChecker;
use stpr_planner::world::{load_world, ModelPath};

fn shared() -> PathBuf {
    stpr::repo_path("../shared/data")
}

pub fn run(rounds: usize) -> anyhow::Result<()> {
    astar_vs_pathfinding(rounds)?;
    index_queries()?;
    rrtstar_vs_ompl()?;
    paper_style_clearance()?;
    Ok(())
}

/// The paper's rule (K random samples per object, prune states within R of a sample)
/// against stpr's exact shapes, on the TurtleBot3 house: the true clearance of the path.
fn paper_style_clearance() -> anyhow::Result<()> {
    use stpr_planner::astar::{self, Connectivity, GridProblem};
    use stpr_planner::sampling::rejection_sample;
    use stpr_planner::validity::{Cloud, Coverage};
    let file =
        shared().join("worlds/turtlebot3_house/turtlebot3_gazebo/worlds/turtlebot3_house.world");
    let world = load_world(&file, &ModelPath::for_file(&file, &[]))?;
    let bounds = world.bounds().unwrap();
    let r = 0.2;
    let problem = GridProblem {
        start: Point::new(-3.0, -2.0, 0.1),
        goal: Point::new(-3.0, 3.0, 0.1),
        goal_tolerance: 0.05,
        resolution: 0.05,
        bounds,
        connectivity: Connectivity::Eight,
        time_budget: None,
    };
    let true_clearance = |path: &[Point]| {
        let mut m = f64::INFINITY;
        for w in path.windows(2) {
            for i in 0..=10 {
                let q = w[0] + (w[1] - w[0]) * (i as f64 / 10.0);
                for c in &world.collisions {
                    m = m.min(c.shape.distance(&q));
                }
            }
        }
        m
    };
    println!(
        "\n### Soundness on the TurtleBot3 house (R = 0.2 m, A* at 5 cm, (-3,-2) -> (-3,3))\n"
    );
    println!("| obstacles as | status | path length | true clearance of the path |");
    println!("| --- | --- | --- | --- |");
    for k in [100usize, 1000, 10000] {
        let mut pts = Vec::new();
        for (i, c) in world.collisions.iter().enumerate() {
            let mut region = stpr_planner::region::ShapeRegion {
                name: c.name.clone(),
                shape: c.shape.clone(),
            };
            pts.extend(rejection_sample(&mut region, &c.aabb, k, 100 * k, i as u64).points);
        }
        let mut checker = ClearanceChecker::new(r, 0.05).with_bounds(bounds);
        checker.add_cloud(Cloud {
            name: "static".into(),
            index: Box::new(GridIndex::new(&pts, r)),
            coverage: Coverage::Random,
        });
        let s = astar::plan(&problem, &checker);
        let (len, clear) = s
            .plan()
            .map(|p| {
                (
                    format!("{:.2} m", p.length),
                    format!("{:.3} m", true_clearance(&p.path)),
                )
            })
            .unwrap_or(("-".into(), "-".into()));
        println!(
            "| K = {k} random samples per object (the paper's rule) | {} | {len} | {clear} |",
            s.name()
        );
    }
    let mut checker = ClearanceChecker::new(r, 0.05).with_bounds(bounds);
    for c in &world.collisions {
        checker.add_shape(c.name.clone(), c.shape.clone());
    }
    let s = astar::plan(&problem, &checker);
    let p = s
        .plan()
        .ok_or_else(|| anyhow::anyhow!("no path with exact shapes"))?;
    println!(
        "| exact shapes (stpr) | {} | {:.2} m | {:.3} m |",
        s.name(),
        p.length,
        true_clearance(&p.path)
    );
    Ok(())
}

const MAPS: [(&str, &str); 5] = [
    ("arena.map", "arena.map.scen"),
    ("den312d.map", "den312d-random-1.scen"),
    ("maze-32-32-2.map", "maze-32-32-2-random-1.scen"),
    ("room-32-32-4.map", "room-32-32-4-random-1.scen"),
    ("random-32-32-10.map", "random-32-32-10-random-1.scen"),
];

fn astar_vs_pathfinding(rounds: usize) -> anyhow::Result<()> {
    println!("### A* on the MovingAI problems (all 2295, octile, no corner cutting)\n");
    println!("| map | problems | stpr A* | pathfinding::astar | stpr expansions/s | pathfinding expansions/s | speed-up |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    let dir = shared().join("movingai");
    for (map, scen) in MAPS {
        let m = GridMap::load(&dir.join(map)).map_err(anyhow::Error::msg)?;
        let problems = load_scenario(&dir.join(scen)).map_err(anyhow::Error::msg)?;
        let mut ours = Vec::new();
        let mut theirs = Vec::new();
        let mut our_exp = 0usize;
        let their_exp = Cell::new(0usize);
        for _ in 0..rounds.max(1) {
            let t = Instant::now();
            our_exp = 0;
            for p in &problems {
                let (len, e) = m.solve(p.start, p.goal);
                our_exp += e;
                std::hint::black_box(len);
            }
            ours.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            their_exp.set(0);
            let w = m.width;
            for p in &problems {
                let goal = p.goal;
                // Integer costs (x1000): pathfinding needs Ord costs.
                let r = pathfinding::prelude::astar(
                    &p.start,
                    |&(x, y)| {
                        their_exp.set(their_exp.get() + 1);
                        let mut out = Vec::with_capacity(8);
                        m.successors(y * w + x, &mut out);
                        out.into_iter().map(move |(id, c)| {
                            ((id % w, id / w), if c > 1.0 { 1414u64 } else { 1000u64 })
                        })
                    },
                    |&(x, y)| {
                        let dx = x.abs_diff(goal.0) as u64;
                        let dy = y.abs_diff(goal.1) as u64;
                        1000 * dx.max(dy) + 414 * dx.min(dy)
                    },
                    |&q| q == goal,
                );
                std::hint::black_box(r);
            }
            theirs.push(t.elapsed().as_secs_f64());
        }
        let (o, t) = (median(ours), median(theirs));
        println!(
            "| {map} | {} | {:.1} ms | {:.1} ms | {:.1} M | {:.1} M | {:.2}x |",
            problems.len(),
            o * 1e3,
            t * 1e3,
            our_exp as f64 / o / 1e6,
            their_exp.get() as f64 / t / 1e6,
            t / o
        );
    }
    println!();
    Ok(())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn index_queries() -> anyhow::Result<()> {
    // A realistic cloud: the TurtleBot3 house's static objects, lattice-sampled at 5 cm.
    let file =
        shared().join("worlds/turtlebot3_house/turtlebot3_gazebo/worlds/turtlebot3_house.world");
    let world = load_world(&file, &ModelPath::for_file(&file, &[]))?;
    let lattice = LatticeSampler { spacing: 0.05 };
    let mut cloud = Vec::new();
    for c in &world.collisions {
        let mut region = stpr_planner::region::ShapeRegion {
            name: c.name.clone(),
            shape: c.shape.clone(),
        };
        cloud.extend(lattice.sample(&mut region, &c.aabb));
    }
    let bounds = world.bounds().unwrap();
    let mut r = rng(5);
    let queries: Vec<Point> = uniform_in_box(
        &Aabb::from_bounds([
            bounds.min.x,
            bounds.max.x,
            bounds.min.y,
            bounds.max.y,
            0.1,
            0.1,
        ]),
        200_000,
        &mut r,
    );
    let radius = 0.2;
    let t = Instant::now();
    let kd = KdIndex::new(&cloud);
    let kd_build = t.elapsed();
    let t = Instant::now();
    let grid = GridIndex::new(&cloud, radius);
    let grid_build = t.elapsed();
    let time = |idx: &dyn ObstacleIndex| {
        let t = Instant::now();
        let hits = queries.iter().filter(|q| idx.any_within(q, radius)).count();
        (t.elapsed(), hits)
    };
    let (kd_t, kd_hits) = time(&kd);
    let (grid_t, grid_hits) = time(&grid);
    anyhow::ensure!(
        kd_hits == grid_hits,
        "the indexes disagree: {kd_hits} vs {grid_hits}"
    );
    println!("### Obstacle index: \"any point within R = 0.2 m\" ({} lattice points of the TurtleBot3 house, 200,000 queries at z = 0.1)\n", cloud.len());
    println!("| index | build | queries/s | ratio |");
    println!("| --- | --- | --- | --- |");
    let qps = |d: Duration| queries.len() as f64 / d.as_secs_f64();
    println!(
        "| kiddo ImmutableKdTree (nearest_one) | {:.1} ms | {:.2} M | 1x |",
        kd_build.as_secs_f64() * 1e3,
        qps(kd_t) / 1e6
    );
    println!(
        "| uniform hash grid (cell = R) | {:.1} ms | {:.2} M | {:.2}x |\n",
        grid_build.as_secs_f64() * 1e3,
        qps(grid_t) / 1e6,
        qps(grid_t) / qps(kd_t)
    );
    Ok(())
}

/// The RRT* problem of the tests: 10 x 10, obstacle [4,6] x [2,8], (1,5) -> (9,5).
fn rrt_problem() -> (RrtProblem, ClearanceChecker) {
    let mut c = ClearanceChecker::new(0.0, 0.02)
        .with_bounds(Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, -1.0, 1.0]));
    c.add_shape(
        "obstacle",
        Shape::Box {
            pose: pose_xyz_rpy(5.0, 5.0, 0.0, 0.0, 0.0, 0.0),
            size: Vector::new(2.0, 6.0, 1.0),
        },
    );
    (
        RrtProblem {
            start: Point::new(1.0, 5.0, 0.0),
            goal: Point::new(9.0, 5.0, 0.0),
            goal_tolerance: 0.1,
            bounds: Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.0, 0.0]),
        },
        c,
    )
}

const OMPL_PROGRAM: &str = r#"
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/util/RandomNumbers.h>
#include <ompl/util/Console.h>
#include <cmath>
#include <cstdio>
#include <cstdlib>
namespace ob = ompl::base; namespace og = ompl::geometric;
// Same inflation as stpr's check radius (edge step / 2 = 0.01).
static bool valid(const ob::State* s) {
  const double* v = s->as<ob::RealVectorStateSpace::StateType>()->values;
  return !(v[0] > 4.0 - 0.01 && v[0] < 6.0 + 0.01 && v[1] > 2.0 - 0.01 && v[1] < 8.0 + 0.01);
}
int main(int argc, char** argv) {
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
  double t = atof(argv[1]); int seed = atoi(argv[2]);
  ompl::RNG::setSeed(seed);
  auto space = std::make_shared<ob::RealVectorStateSpace>(2);
  space->setBounds(0.0, 10.0);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(valid);
  si->setStateValidityCheckingResolution(0.002);  // 0.02 m of the 14.1 m extent
  si->setup();
  ob::ScopedState<> start(space), goal(space);
  start[0] = 1; start[1] = 5; goal[0] = 9; goal[1] = 5;
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  pdef->setStartAndGoalStates(start, goal, 0.1);
  auto obj = std::make_shared<ob::PathLengthOptimizationObjective>(si);
  obj->setCostThreshold(ob::Cost(0.0));  // never satisfied: use the whole time
  pdef->setOptimizationObjective(obj);
  auto planner = std::make_shared<og::RRTstar>(si);
  planner->setRange(1.0); planner->setGoalBias(0.05); planner->setRewireFactor(1.1);
  planner->setKNearest(false);
  planner->setProblemDefinition(pdef); planner->setup();
  auto solved = planner->solve(ob::timedPlannerTerminationCondition(t));
  if (!solved || !pdef->hasExactSolution()) { printf("none\n"); return 0; }
  auto path = pdef->getSolutionPath()->as<og::PathGeometric>();
  const double* last = path->getStates().back()->as<ob::RealVectorStateSpace::StateType>()->values;
  // stpr's paths end exactly at the goal; add OMPL's last hop to it for a fair length.
  printf("%.6f\n", path->length() + std::hypot(last[0] - 9.0, last[1] - 5.0));
}
"#;

fn rrtstar_vs_ompl() -> anyhow::Result<()> {
    let (problem, checker) = rrt_problem();
    let optimum = 6.0 * 2f64.sqrt() + 2.0;
    let budgets = [0.02, 0.05, 0.1, 0.2, 0.5, 1.0];
    let seeds = 0..5u64;
    let ours: Vec<f64> = budgets
        .iter()
        .map(|&t| {
            let costs: Vec<f64> = seeds
                .clone()
                .map(|seed| {
                    let cfg = RrtStarConfig {
                        step: 1.0,
                        max_iterations: usize::MAX,
                        time_budget: Some(Duration::from_secs_f64(t)),
                        seed,
                        ..Default::default()
                    };
                    rrtstar::plan(&problem, &cfg, &checker)
                        .plan()
                        .map(|p| p.length)
                        .unwrap_or(f64::NAN)
                })
                .collect();
            costs.iter().sum::<f64>() / costs.len() as f64
        })
        .collect();
    let ompl = ompl_costs(&budgets, seeds.clone());
    println!("### RRT* on the 10 x 10 box (obstacle [4,6] x [2,8], optimum {optimum:.5}), mean path length of 5 seeds\n");
    println!("| time budget | stpr RRT* | OMPL 1.5 RRT* |");
    println!("| --- | --- | --- |");
    for (i, t) in budgets.iter().enumerate() {
        let o = match &ompl {
            Ok(v) => format!("{:.4}", v[i]),
            Err(_) => "-".into(),
        };
        println!("| {:.0} ms | {:.4} | {o} |", t * 1e3, ours[i]);
    }
    match &ompl {
        Ok(v) => {
            let target = v[budgets.len() - 1];
            let when = budgets
                .iter()
                .zip(&ours)
                .find(|(_, c)| **c <= target)
                .map(|(t, _)| *t);
            match when {
                Some(t) => println!(
                    "\nstpr reaches OMPL's {:.0} ms cost ({target:.4}) within {:.0} ms: {:.0}x less time.",
                    budgets[budgets.len() - 1] * 1e3,
                    t * 1e3,
                    budgets[budgets.len() - 1] / t
                ),
                None => println!("\nstpr does not reach OMPL's 1 s cost ({target:.4}) within the budgets tried."),
            }
        }
        Err(e) => println!("\nOMPL not measured: {e}"),
    }
    Ok(())
}

fn ompl_costs(budgets: &[f64], seeds: std::ops::Range<u64>) -> anyhow::Result<Vec<f64>> {
    let include = Path::new("/usr/include/ompl-1.5");
    anyhow::ensure!(
        include.exists(),
        "OMPL headers not found (apt-get install libompl-dev)"
    );
    let dir = std::env::temp_dir().join(format!("stpr-ompl-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let src = dir.join("rrtstar.cpp");
    let exe = dir.join("rrtstar");
    std::fs::write(&src, OMPL_PROGRAM)?;
    let out = Command::new("g++")
        .args([
            "-O2",
            "-std=c++17",
            "-I/usr/include/ompl-1.5",
            "-I/usr/include/eigen3",
        ])
        .arg(&src)
        .arg("-o")
        .arg(&exe)
        .arg("-lompl")
        .output()?;
    anyhow::ensure!(
        out.status.success(),
        "compiling the OMPL program failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut means = Vec::new();
    for &t in budgets {
        let mut sum = 0.0;
        let mut n = 0.0;
        for seed in seeds.clone() {
            let o = Command::new(&exe)
                .arg(t.to_string())
                .arg((seed + 1).to_string())
                .output()?;
            let text = String::from_utf8_lossy(&o.stdout);
            sum += text.trim().parse::<f64>().unwrap_or(f64::NAN);
            n += 1.0;
        }
        means.push(sum / n);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(means)
}
