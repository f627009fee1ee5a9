//! The planners on benchmarks with known answers.

use stpr_planner::astar::{self, Connectivity, GridProblem};
use stpr_planner::geometry::{pose_xyz_rpy, Aabb, Point, Vector};
use stpr_planner::movingai::{load_scenario, run, GridMap};
use stpr_planner::rrtstar::{self, RrtProblem, RrtStarConfig};
use stpr_planner::shape::Shape;
use stpr_planner::status::PlanStatus;
use stpr_planner::validity::ClearanceChecker;
use stpr_planner::world::{load_world, ModelPath};
use stpr_testkit::shared;

#[test]
fn movingai_all_2295_problems_optimal() {
    let mut total = 0;
    let mut optimal = 0;
    for (map, scen) in [
        ("arena.map", "arena.map.scen"),
        ("den312d.map", "den312d-random-1.scen"),
        ("maze-32-32-2.map", "maze-32-32-2-random-1.scen"),
        ("room-32-32-4.map", "room-32-32-4-random-1.scen"),
        ("random-32-32-10.map", "random-32-32-10-random-1.scen"),
    ] {
        let m = GridMap::load(&shared::movingai(map)).unwrap();
        let problems = load_scenario(&shared::movingai(scen)).unwrap();
        let solved = run(&m, &problems);
        total += solved.len();
        optimal += solved.iter().filter(|s| s.optimal).count();
        for s in solved.iter().filter(|s| !s.optimal).take(3) {
            eprintln!(
                "{map}: {:?} -> {:?} got {:?}, optimal {}",
                s.problem.start, s.problem.goal, s.length, s.problem.optimal
            );
        }
    }
    assert_eq!((optimal, total), (2295, 2295));
}

/// Walls as boxes from z = 0 to 1 in the plane.
fn wall(x0: f64, x1: f64, y0: f64, y1: f64) -> Shape {
    Shape::Box {
        pose: pose_xyz_rpy((x0 + x1) / 2.0, (y0 + y1) / 2.0, 0.5, 0.0, 0.0, 0.0),
        size: Vector::new(x1 - x0, y1 - y0, 1.0),
    }
}

fn box_world(radius: f64, step: f64, obstacles: &[Shape]) -> ClearanceChecker {
    let mut c = ClearanceChecker::new(radius, step)
        .with_bounds(Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, -1.0, 1.0]));
    for (i, s) in obstacles.iter().enumerate() {
        c.add_shape(format!("obstacle_{i}"), s.clone());
    }
    c
}

#[test]
fn rrtstar_reaches_the_known_optimum_within_two_percent() {
    // 10 x 10, obstacle [4,6] x [2,8], start (1,5), goal (9,5): the optimum (a point
    // robot) is 6 sqrt 2 + 2 = 10.48528.
    let checker = box_world(0.0, 0.02, &[wall(4.0, 6.0, 2.0, 8.0)]);
    let problem = RrtProblem {
        start: Point::new(1.0, 5.0, 0.0),
        goal: Point::new(9.0, 5.0, 0.0),
        goal_tolerance: 0.1,
        bounds: Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.0, 0.0]),
    };
    let cfg = RrtStarConfig {
        step: 1.0,
        max_iterations: 30_000,
        seed: 7,
        ..Default::default()
    };
    let PlanStatus::Found(plan) = rrtstar::plan(&problem, &cfg, &checker) else {
        panic!("no path")
    };
    let optimum = 6.0 * 2f64.sqrt() + 2.0;
    assert!(
        plan.length >= optimum - 1e-6,
        "shorter than the optimum: {}",
        plan.length
    );
    assert!(
        plan.length <= optimum * 1.02,
        "{} is more than 2% above {optimum}",
        plan.length
    );
    assert_eq!(plan.path.first(), Some(&problem.start));
    assert_eq!(plan.path.last(), Some(&problem.goal));
    for w in plan.path.windows(2) {
        assert!(checker.edge_valid(&w[0], &w[1]));
    }
    // Same seed, same path.
    let again = rrtstar::plan(&problem, &cfg, &checker);
    assert_eq!(again.plan().unwrap().length, plan.length);
}

/// The stopping rule: with convergence on, RRT* stops once the best cost has gained
/// less than the set fraction over the window (well before a large iteration budget),
/// says so, and the path is still near the optimum; with it off, it runs every
/// iteration and says the budget stopped it.
#[test]
fn rrtstar_stops_when_the_cost_has_converged_and_says_what_stopped_it() {
    let checker = box_world(0.0, 0.02, &[wall(4.0, 6.0, 2.0, 8.0)]);
    let problem = RrtProblem {
        start: Point::new(1.0, 5.0, 0.0),
        goal: Point::new(9.0, 5.0, 0.0),
        goal_tolerance: 0.1,
        bounds: Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.0, 0.0]),
    };
    let rule = rrtstar::Convergence {
        window: 3_000,
        relative: 0.001,
    };
    let converging = RrtStarConfig {
        step: 1.0,
        max_iterations: 400_000,
        seed: 7,
        convergence: Some(rule),
        ..Default::default()
    };
    let PlanStatus::Found(plan) = rrtstar::plan(&problem, &converging, &checker) else {
        panic!("no path")
    };
    assert_eq!(plan.stats.stopped_by, Some("cost_converged"));
    assert!(
        plan.stats.expansions < 400_000,
        "{} iterations",
        plan.stats.expansions
    );
    assert!(plan.stats.expansions >= rule.window);
    // The optimum for a point robot (solved by hand): 6 sqrt 2 + 2.
    let optimum = 6.0 * 2f64.sqrt() + 2.0;
    assert!(plan.length >= optimum - 1e-6 && plan.length <= optimum * 1.05);

    let fixed = RrtStarConfig {
        max_iterations: 4_000,
        convergence: None,
        ..converging
    };
    let PlanStatus::Found(plan) = rrtstar::plan(&problem, &fixed, &checker) else {
        panic!("no path")
    };
    assert_eq!(plan.stats.stopped_by, Some("iteration_budget"));
    assert_eq!(plan.stats.expansions, 4_000);

    // No path at all: the rule never fires, the budget ends the search.
    let walled = box_world(0.0, 0.02, &[wall(7.0, 7.5, 0.0, 10.0)]);
    let s = rrtstar::plan(
        &problem,
        &RrtStarConfig {
            max_iterations: 10_000,
            ..converging
        },
        &walled,
    );
    let PlanStatus::NoPathWithinBudget { stats } = s else {
        panic!("{}", s.name())
    };
    assert_eq!(
        (stats.expansions, stats.stopped_by),
        (10_000, Some("iteration_budget"))
    );
}

#[test]
fn a_walled_in_goal_is_proved_infeasible_and_rrtstar_never_finds_it() {
    let cage = [
        wall(6.0, 8.0, 6.0, 6.2),
        wall(6.0, 8.0, 7.8, 8.0),
        wall(6.0, 6.2, 6.0, 8.0),
        wall(7.8, 8.0, 6.0, 8.0),
    ];
    let checker = box_world(0.2, 0.05, &cage);
    let problem = GridProblem {
        start: Point::new(1.0, 1.0, 0.1),
        goal: Point::new(7.0, 7.0, 0.1),
        goal_tolerance: 0.1,
        resolution: 0.1,
        bounds: Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.0, 0.2]),
        connectivity: Connectivity::Eight,
        time_budget: None,
    };
    match astar::plan(&problem, &checker) {
        PlanStatus::Infeasible { stats } => assert!(stats.expansions > 5000, "{stats:?}"),
        other => panic!("expected infeasible, got {}", other.name()),
    }
    let rp = RrtProblem {
        start: problem.start,
        goal: problem.goal,
        goal_tolerance: 0.1,
        bounds: Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.1, 0.1]),
    };
    for seed in 0..3 {
        let cfg = RrtStarConfig {
            max_iterations: 5000,
            seed,
            ..Default::default()
        };
        let s = rrtstar::plan(&rp, &cfg, &checker);
        assert_eq!(s.name(), "no_path_within_budget");
    }
}

#[test]
fn astar_is_optimal_on_the_lattice_and_reports_bad_endpoints() {
    let checker = box_world(0.2, 0.05, &[]);
    let mut problem = GridProblem {
        start: Point::new(1.0, 1.0, 0.1),
        goal: Point::new(4.0, 2.0, 0.1),
        goal_tolerance: 0.08,
        resolution: 0.1,
        bounds: Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.0, 0.2]),
        connectivity: Connectivity::Eight,
        time_budget: None,
    };
    let PlanStatus::Found(plan) = astar::plan(&problem, &checker) else {
        panic!()
    };
    // Octile distance from (1,1) to (4,2): 2 + sqrt(2).
    assert!(
        (plan.length - (2.0 + 2f64.sqrt())).abs() < 1e-9,
        "{}",
        plan.length
    );
    // A wall in the way makes it longer but still found.
    let walled = box_world(0.2, 0.05, &[wall(2.5, 2.7, 0.0, 6.0)]);
    let PlanStatus::Found(around) = astar::plan(&problem, &walled) else {
        panic!()
    };
    assert!(around.length > plan.length + 5.0);
    for w in around.path.windows(2) {
        assert!(walled.edge_valid(&w[0], &w[1]));
    }
    problem.start = Point::new(2.6, 1.0, 0.1);
    match astar::plan(&problem, &walled) {
        PlanStatus::InvalidStart { reason } => assert!(reason.contains("obstacle_0"), "{reason}"),
        other => panic!("{}", other.name()),
    }
    problem.start = Point::new(1.0, 1.0, 0.1);
    problem.goal = Point::new(2.55, 3.0, 0.1);
    assert_eq!(astar::plan(&problem, &walled).name(), "invalid_goal");
}

#[test]
fn astar_in_3d_goes_over_a_low_wall() {
    // A wall 0.5 m high across the whole room: impassable in the plane, passable in 3D.
    let low = Shape::Box {
        pose: pose_xyz_rpy(5.0, 5.0, 0.25, 0.0, 0.0, 0.0),
        size: Vector::new(0.2, 10.0, 0.5),
    };
    let checker = box_world(0.1, 0.05, &[low]);
    let mut problem = GridProblem {
        start: Point::new(2.0, 5.0, 0.2),
        goal: Point::new(8.0, 5.0, 0.2),
        goal_tolerance: 0.2,
        resolution: 0.2,
        bounds: Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.0, 1.0]),
        connectivity: Connectivity::Eight,
        time_budget: None,
    };
    assert_eq!(astar::plan(&problem, &checker).name(), "infeasible");
    problem.connectivity = Connectivity::TwentySix;
    let PlanStatus::Found(plan) = astar::plan(&problem, &checker) else {
        panic!()
    };
    assert!(plan.path.iter().any(|p| p.z > 0.55), "went over");
}

#[test]
fn turtlebot3_house_path_between_rooms_keeps_clearance() {
    let file = shared::world("turtlebot3_house/turtlebot3_gazebo/worlds/turtlebot3_house.world");
    let world = load_world(&file, &ModelPath::for_file(&file, &[])).unwrap();
    let r = 0.2;
    let mut checker = ClearanceChecker::new(r, 0.05).with_bounds(world.bounds().unwrap());
    for c in &world.collisions {
        checker.add_shape(c.name.clone(), c.shape.clone());
    }
    // From the lower room to the room above it; the wall between them runs along y ~ 0.
    let problem = GridProblem {
        start: Point::new(-3.0, -2.0, 0.1),
        goal: Point::new(-3.0, 3.0, 0.1),
        goal_tolerance: 0.05,
        resolution: 0.05,
        bounds: world.bounds().unwrap(),
        connectivity: Connectivity::Eight,
        time_budget: None,
    };
    let PlanStatus::Found(plan) = astar::plan(&problem, &checker) else {
        panic!("no path between the rooms")
    };
    assert!(
        plan.length > 5.5,
        "a straight line would go through the wall: {}",
        plan.length
    );
    let mut min_clear = f64::INFINITY;
    for w in plan.path.windows(2) {
        for i in 0..=20 {
            let q = w[0] + (w[1] - w[0]) * (i as f64 / 20.0);
            for c in &world.collisions {
                min_clear = min_clear.min(c.shape.distance(&q));
            }
        }
    }
    assert!(
        min_clear >= r - 1e-9,
        "the path comes within {min_clear} of a wall"
    );
    // It crosses the wall's line through a gap (a doorway).
    assert!(plan
        .path
        .windows(2)
        .any(|w| (w[0].y < 0.0) != (w[1].y < 0.0)));
}

#[test]
fn rrtstar_in_3d_finds_a_valid_path_around_a_pillar() {
    let pillar = Shape::Box {
        pose: pose_xyz_rpy(5.0, 5.0, 1.0, 0.0, 0.0, 0.0),
        size: Vector::new(2.0, 2.0, 2.0),
    };
    let mut checker = ClearanceChecker::new(0.1, 0.05)
        .with_bounds(Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.0, 2.0]));
    checker.add_shape("pillar", pillar);
    let problem = RrtProblem {
        start: Point::new(2.0, 5.0, 1.0),
        goal: Point::new(8.0, 5.0, 1.0),
        goal_tolerance: 0.3,
        bounds: Aabb::from_bounds([0.0, 10.0, 0.0, 10.0, 0.0, 2.0]),
    };
    let cfg = RrtStarConfig {
        dims: 3,
        step: 1.0,
        max_iterations: 4000,
        seed: 3,
        ..Default::default()
    };
    let PlanStatus::Found(plan) = rrtstar::plan(&problem, &cfg, &checker) else {
        panic!("no 3D path")
    };
    assert!(
        plan.path.iter().any(|p| (p.z - 1.0).abs() > 1e-6),
        "it used the third dimension"
    );
    assert!(plan.length > 6.0 && plan.length < 8.5, "{}", plan.length);
    for w in plan.path.windows(2) {
        assert!(checker.edge_valid(&w[0], &w[1]));
    }
}
