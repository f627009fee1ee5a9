//! Planning times on the two Gazebo houses, meshes as boxes with the paper's sphere
//! ("before") against triangles with the Waffle cylinder ("after"), in one run.
//!
//! `cargo run --release -p stpr-bench -- worlds` prints a markdown table.
use std::path::PathBuf;
use std::time::Instant;

use stpr_planner::astar::{self, Connectivity, GridProblem};
use stpr_planner::body::Body;
use stpr_planner::geometry::Point;
use stpr_planner::status::PlanStatus;
use stpr_planner::validity::ClearanceChecker;
use stpr_planner::world::{load_world, ModelPath, World};

fn data(rel: &str) -> PathBuf {
    stpr::repo_path("../shared/data/worlds").join(rel)
}

/// The AWS route's waypoints (routes/route.yaml), x and y.
const AWS_ROUTE: [(f64, f64); 9] = [
    (5.18359947205, 1.49744713306),
    (8.28222084045, 2.15264034271),
    (8.30155944824, 1.45175802708),
    (2.79818558693, -3.52509260178),
    (2.74850773811, -1.83957350254),
    (-5.90015792847, -3.1342818737),
    (-5.64541149139, -2.90587878227),
    (-5.38433218002, -3.19463539124),
    (-5.41667556763, -3.14395284653),
];

const HEIGHT: f64 = 0.1;

fn checker(world: &World, body: Body, as_boxes: bool) -> (ClearanceChecker, f64) {
    let t = Instant::now();
    let mut c = ClearanceChecker::with_body(body, 0.05).with_bounds(world.bounds().unwrap());
    for col in &world.collisions {
        let s = if as_boxes {
            col.shape.as_bounding_box()
        } else {
            col.shape.clone()
        };
        c.add_shape(col.name.clone(), s);
    }
    (c, t.elapsed().as_secs_f64())
}

fn row(world: &str, leg: &str, model: &str, load: f64, build: f64, s: &PlanStatus, t: f64) {
    let len = s
        .plan()
        .map_or("-".to_owned(), |p| format!("{:.2}", p.length));
    println!(
        "| {world} | {leg} | {model} | {load:.3} | {build:.4} | {t:.3} | {} | {len} |",
        s.name()
    );
}

fn plan(c: &ClearanceChecker, world: &World, a: (f64, f64), b: (f64, f64)) -> (PlanStatus, f64) {
    let p = GridProblem {
        start: Point::new(a.0, a.1, HEIGHT),
        goal: Point::new(b.0, b.1, HEIGHT),
        goal_tolerance: 0.05,
        resolution: 0.05,
        bounds: world.bounds().unwrap(),
        connectivity: Connectivity::Eight,
        time_budget: None,
    };
    let t = Instant::now();
    let s = astar::plan(&p, c);
    (s, t.elapsed().as_secs_f64())
}

pub fn run() -> anyhow::Result<()> {
    println!(
        "| world | leg | model | world load s | checker build s | plan s | status | length m |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let file = data("turtlebot3_house/turtlebot3_gazebo/worlds/turtlebot3_house.world");
    let t = Instant::now();
    let tb3 = load_world(&file, &ModelPath::for_file(&file, &[])).unwrap();
    let load = t.elapsed().as_secs_f64();
    let models = [
        (
            "mesh as its AABB, sphere R 0.20",
            Body::Sphere { radius: 0.2 },
            true,
        ),
        (
            "mesh triangles, sphere R 0.20",
            Body::Sphere { radius: 0.2 },
            false,
        ),
        ("mesh triangles, Waffle cylinder", Body::waffle(), false),
    ];
    for (name, body, boxes) in models {
        let (c, build) = checker(&tb3, body, boxes);
        let (s, t) = plan(&c, &tb3, (-3.0, -2.0), (-3.0, 3.0));
        row(
            "turtlebot3_house",
            "(-3,-2)->(-3,3)",
            name,
            load,
            build,
            &s,
            t,
        );
    }
    let file = data("aws_small_house/worlds/small_house.world");
    let t = Instant::now();
    let aws = load_world(&file, &ModelPath::for_file(&file, &[])).unwrap();
    let load = t.elapsed().as_secs_f64();
    let models = [
        (
            "mesh as its AABB, sphere R 0.22",
            Body::Sphere { radius: 0.22 },
            true,
        ),
        (
            "mesh triangles, sphere R 0.22",
            Body::Sphere { radius: 0.22 },
            false,
        ),
        ("mesh triangles, Waffle cylinder", Body::waffle(), false),
    ];
    for (name, body, boxes) in models {
        let (c, build) = checker(&aws, body, boxes);
        let mut total = 0.0;
        for i in 0..AWS_ROUTE.len() - 1 {
            let (s, t) = plan(&c, &aws, AWS_ROUTE[i], AWS_ROUTE[i + 1]);
            total += t;
            row(
                "aws_small_house",
                &format!("{} -> {}", i + 1, i + 2),
                name,
                load,
                build,
                &s,
                t,
            );
        }
        println!("| aws_small_house | all 8 legs | {name} | | | {total:.3} | | |");
    }
    Ok(())
}
