//! The AWS RoboMaker small house along its own route, with the Waffle body: every leg
//! is found, and every path is checked here against the raw triangles by brute force.

use stpr_planner::astar::{self, Connectivity, GridProblem};
use stpr_planner::body::Body;
use stpr_planner::geometry::Point;
use stpr_planner::shape::Shape;
use stpr_planner::status::PlanStatus;
use stpr_planner::validity::ClearanceChecker;
use stpr_planner::world::{load_world, ModelPath, World};
use stpr_testkit::aws::{self, ROUTE};

fn aws() -> World {
    let file = aws::world_file();
    load_world(&file, &ModelPath::for_file(&file, &[])).unwrap()
}

fn seg_dist(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 == 0.0 {
        0.0
    } else {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    };
    (p[0] - a[0] - t * d[0]).hypot(p[1] - a[1] - t * d[1])
}

/// Horizontal distance from `p` to the slice of triangle `t` by the plane at height `z`
/// (a segment, or the whole triangle when it lies in that plane).
fn slice_distance(p: [f64; 2], t: &[Point; 3], z: f64) -> f64 {
    if t.iter().all(|v| v.z == z) {
        let c = t.map(|v| [v.x, v.y]);
        let side = |a: [f64; 2], b: [f64; 2]| {
            (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
        };
        let s = [side(c[0], c[1]), side(c[1], c[2]), side(c[2], c[0])];
        if s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0) {
            return 0.0;
        }
        return (0..3)
            .map(|i| seg_dist(p, c[i], c[(i + 1) % 3]))
            .fold(f64::INFINITY, f64::min);
    }
    let mut pts: Vec<[f64; 2]> = Vec::new();
    for i in 0..3 {
        let (a, b) = (t[i], t[(i + 1) % 3]);
        if a.z == z {
            pts.push([a.x, a.y]);
        }
        if (a.z - z) * (b.z - z) < 0.0 {
            let s = (z - a.z) / (b.z - a.z);
            pts.push([a.x + s * (b.x - a.x), a.y + s * (b.y - a.y)]);
        }
    }
    match pts.len() {
        0 => f64::INFINITY,
        1 => seg_dist(p, pts[0], pts[0]),
        _ => {
            // Collinear points: the slice runs between the two farthest apart.
            let mut best = (0, 1, -1.0);
            for i in 0..pts.len() {
                for j in i + 1..pts.len() {
                    let d = (pts[i][0] - pts[j][0]).hypot(pts[i][1] - pts[j][1]);
                    if d > best.2 {
                        best = (i, j, d);
                    }
                }
            }
            seg_dist(p, pts[best.0], pts[best.1])
        }
    }
}

struct Tri {
    t: [Point; 3],
    lo: [f64; 3],
    hi: [f64; 3],
}

/// Every triangle of the world's meshes, and its box.
fn triangles(w: &World) -> Vec<Tri> {
    let mut out = Vec::new();
    for c in &w.collisions {
        if let Shape::Mesh { mesh, .. } = &c.shape {
            for i in 0..mesh.triangle_count() {
                let t = mesh.triangle(i);
                let lo = [0, 1, 2].map(|a| t.iter().map(|v| v[a]).fold(f64::INFINITY, f64::min));
                let hi =
                    [0, 1, 2].map(|a| t.iter().map(|v| v[a]).fold(f64::NEG_INFINITY, f64::max));
                out.push(Tri { t, lo, hi });
            }
        }
    }
    out
}

/// The smallest horizontal distance from `q` to any triangle or ball part at heights
/// `z_min..=z_max` (1 cm steps), looking only as far as `reach`.
fn brute_clearance(w: &World, tris: &[Tri], q: &Point, z_min: f64, z_max: f64, reach: f64) -> f64 {
    let mut levels: Vec<f64> = (0..)
        .map(|k| z_min + 0.01 * k as f64)
        .take_while(|z| *z < z_max)
        .collect();
    levels.push(z_max);
    let p = [q.x, q.y];
    let mut best = f64::INFINITY;
    for t in tris {
        if t.hi[2] < z_min || t.lo[2] > z_max {
            continue;
        }
        let dx = (t.lo[0] - p[0]).max(p[0] - t.hi[0]).max(0.0);
        let dy = (t.lo[1] - p[1]).max(p[1] - t.hi[1]).max(0.0);
        if dx.hypot(dy) >= reach {
            continue;
        }
        for &z in &levels {
            best = best.min(slice_distance(p, &t.t, z));
        }
    }
    for c in &w.collisions {
        if let Shape::Sphere { center, radius } = &c.shape {
            for &z in &levels {
                let h2 = radius * radius - (z - center.z).powi(2);
                if h2 > 0.0 {
                    best =
                        best.min(((p[0] - center.x).hypot(p[1] - center.y) - h2.sqrt()).max(0.0));
                }
            }
        }
    }
    best
}

#[test]
fn the_route_is_plannable_with_the_waffle_and_every_path_keeps_its_radius() {
    let w = aws();
    let wall = w
        .collisions
        .iter()
        .find(|c| c.name.contains("HouseWallB_01"))
        .unwrap();
    assert_eq!(wall.shape.triangle_count(), Some(241));
    let body = Body::waffle();
    let Body::Cylinder {
        radius,
        z_min,
        z_max,
    } = body
    else {
        unreachable!()
    };
    let mut checker = ClearanceChecker::with_body(body, 0.05).with_bounds(w.bounds().unwrap());
    for c in &w.collisions {
        checker.add_shape(c.name.clone(), c.shape.clone());
    }
    // As boxes (the old model) the walls' box is the whole house: no start is valid.
    let mut boxes = ClearanceChecker::with_body(body, 0.05).with_bounds(w.bounds().unwrap());
    for c in &w.collisions {
        boxes.add_shape(c.name.clone(), c.shape.as_bounding_box());
    }
    let start = Point::new(ROUTE[0].0, ROUTE[0].1, 0.1);
    assert!(boxes.conflict(&start).is_some());
    assert_eq!(checker.conflict(&start), None);

    let tris = triangles(&w);
    let mut detours = 0;
    let mut closest = f64::INFINITY;
    for leg in ROUTE.windows(2) {
        let (a, b) = (
            Point::new(leg[0].0, leg[0].1, 0.1),
            Point::new(leg[1].0, leg[1].1, 0.1),
        );
        let problem = GridProblem {
            start: a,
            goal: b,
            goal_tolerance: 0.05,
            resolution: 0.05,
            bounds: w.bounds().unwrap(),
            connectivity: Connectivity::Eight,
            time_budget: None,
        };
        let PlanStatus::Found(plan) = astar::plan(&problem, &checker) else {
            panic!(
                "no path {a} -> {b}: {}",
                astar::plan(&problem, &checker).name()
            )
        };
        assert!((plan.path.last().unwrap() - b).norm() <= 0.05);
        if !checker.edge_valid(&a, &b) {
            detours += 1;
            assert!(plan.length > (b - a).norm() + 0.01, "{a} -> {b}");
        }
        let mut min = f64::INFINITY;
        for s in plan.path.windows(2) {
            let n = ((s[1] - s[0]).norm() / 0.01).ceil().max(1.0) as usize;
            for i in 0..=n {
                let q = s[0] + (s[1] - s[0]) * (i as f64 / n as f64);
                min = min.min(brute_clearance(&w, &tris, &q, z_min, z_max, radius + 0.3));
            }
        }
        assert!(
            min >= radius - 1e-9,
            "{a} -> {b} comes within {min} of a triangle"
        );
        // Shortest paths hug something: within a lattice step of the check radius.
        closest = closest.min(min);
    }
    // Walls or furniture stand between some waypoints: the paths go round them.
    assert!(detours >= 2, "{detours}");
    assert!(closest < checker.check_radius() + 0.05, "{closest}");
}

#[test]
fn the_sphere_model_is_blocked_by_the_floor_at_planning_height() {
    let w = aws();
    let mut c = ClearanceChecker::new(0.22, 0.05);
    for col in &w.collisions {
        c.add_shape(col.name.clone(), col.shape.clone());
    }
    let start = Point::new(ROUTE[0].0, ROUTE[0].1, 0.1);
    assert!(
        c.conflict(&start).unwrap().contains("FloorB_01"),
        "{:?}",
        c.conflict(&start)
    );
    // Lifted clear of the floor, the sphere fits at the first waypoint.
    assert_eq!(c.conflict(&Point::new(start.x, start.y, 0.3)), None);
}
