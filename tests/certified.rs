//! Certified planning end to end, minus the LLM: predicates loaded into the sandbox and
//! compiled, their boxes evaluated by the interval guest inside wasmtime, the plan made
//! on cells. Every answer is checked against geometry solved by hand in the test,
//! including the cases sampling gets wrong (sheets thinner than any sample spacing,
//! doors barely wider than the robot).

use std::path::{Path, PathBuf};

use stpr::outcome::PlanOutcome;
use stpr::pipeline::{self, PathCertificate, PlanMode, PlanOptions, PlanReport, Sampling};
use stpr::scenario::Scenario;
use stpr_planner::geometry::Aabb;
use stpr_runtime::{Sandbox, TierUsed};

const R: f64 = 0.2;
/// Walls: x0, x1, y0, y1 (2.5 m tall boxes).
type Wall = [f64; 4];

/// A 6 x 3 m room, its four outer walls, and a dividing wall at x in [2.5, 3.5] with a
/// door from y = 1 to y = 1 + `door`.
fn room_with_door(door: f64) -> Vec<Wall> {
    vec![
        [-0.1, 6.1, -0.1, 0.0],
        [-0.1, 6.1, 3.0, 3.1],
        [-0.1, 0.0, 0.0, 3.0],
        [6.0, 6.1, 0.0, 3.0],
        [2.5, 3.5, 0.0, 1.0],
        [2.5, 3.5, 1.0 + door, 3.0],
    ]
}

fn sdf(walls: &[Wall]) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<sdf version=\"1.7\"><world name=\"t\">\n");
    for (i, w) in walls.iter().enumerate() {
        let (cx, cy) = (0.5 * (w[0] + w[1]), 0.5 * (w[2] + w[3]));
        let (sx, sy) = (w[1] - w[0], w[3] - w[2]);
        s += &format!(
            "<model name=\"wall{i}\"><static>true</static><pose>{cx} {cy} 1.25 0 0 0</pose><link name=\"l\"><collision name=\"c\"><geometry><box><size>{sx} {sy} 2.5</size></box></geometry></collision></link></model>\n"
        );
    }
    s + "</world></sdf>\n"
}

/// One constraint: the predicate's object, its source, and its (generous) bbox.
struct Constraint {
    object: &'static str,
    source: String,
    bbox: [f64; 6],
}

fn scenario(
    dir: &Path,
    walls: &[Wall],
    cs: &[Constraint],
    start: [f64; 2],
    goal: [f64; 2],
) -> PathBuf {
    std::fs::write(dir.join("world.sdf"), sdf(walls)).unwrap();
    let mut t = format!(
        "name = \"t\"\ndescription = \"t\"\nworld = \"world.sdf\"\nrole = \"r\"\n\
         start = [{}, {}, 0.1]\ngoal = [{}, {}, 0.1]\ngoal_tolerance = 0.05\n\
         robot_radius = {R}\nplanning_height = 0.1\nresolution = 0.05\nexpected = \"solvable\"\n",
        start[0], start[1], goal[0], goal[1]
    );
    for c in cs {
        t += &format!(
            "[[objects]]\nname = \"{0}\"\nposition = [3.0, 1.5, 0.0]\ndescription = \"d\"\n\
             [[constraints]]\nobject = \"{0}\"\ninstruction = \"avoid it\"\n",
            c.object
        );
    }
    let p = dir.join("scenario.toml");
    std::fs::write(&p, t).unwrap();
    p
}

fn sandbox() -> Sandbox {
    Sandbox::new().expect("sandbox")
}

fn plan(
    walls: &[Wall],
    cs: &[Constraint],
    start: [f64; 2],
    goal: [f64; 2],
    opts: &PlanOptions,
) -> PlanReport {
    let dir = tempfile::tempdir().unwrap();
    let path = scenario(dir.path(), walls, cs, start, goal);
    let (s, world) = Scenario::load_with_world(&path).unwrap();
    let sb = sandbox();
    let mut regions: Vec<pipeline::SandboxRegion> = cs
        .iter()
        .map(|c| pipeline::SandboxRegion {
            name: c.object.to_string(),
            predicate: sb.load(&c.source, Some(c.object)).unwrap(),
            bbox: Aabb::from_bounds(c.bbox),
        })
        .collect();
    pipeline::run(&s, &world, &mut regions, 0.0, opts)
}

fn certified() -> PlanOptions {
    PlanOptions {
        sampling: Sampling::Certified,
        ..Default::default()
    }
}

/// Horizontal distance from (x, y) to an axis-aligned rectangle.
fn rect_distance(w: &[f64; 4], x: f64, y: f64) -> f64 {
    let dx = (w[0] - x).max(x - w[1]).max(0.0);
    let dy = (w[2] - y).max(y - w[3]).max(0.0);
    dx.hypot(dy)
}

/// Walks the path at 1 mm steps and returns the smallest of `clearance` along it.
fn worst_along(r: &PlanReport, clearance: impl Fn(f64, f64) -> f64) -> f64 {
    let mut worst = f64::INFINITY;
    for w in r.path.windows(2) {
        let (a, b) = (w[0], w[1]);
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / 0.001).ceil().max(1.0) as usize;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            worst = worst.min(clearance(
                a[0] + t * (b[0] - a[0]),
                a[1] + t * (b[1] - a[1]),
            ));
        }
    }
    worst
}

fn sheet(t: f64) -> Constraint {
    // A laser tripwire across the door, with the lazy whole-room box an LLM writes.
    Constraint {
        object: "tripwire",
        source: format!(
            "def is_in_constraints_tripwire(x, y, z):\n    return abs(x - 3.0) <= {} and 1.0 <= y <= 2.0\n",
            t / 2.0
        ),
        bbox: [0.0, 6.0, 0.0, 3.0, 0.0, 2.5],
    }
}

#[test]
fn sheets_across_the_only_door_are_proved_infeasible_at_every_resolution() {
    let walls = room_with_door(1.0);
    for t in [0.001, 0.005, 0.02] {
        for min_cell in [0.01, 0.004] {
            let opts = PlanOptions {
                min_cell,
                ..certified()
            };
            let r = plan(&walls, &[sheet(t)], [1.0, 1.5], [5.0, 1.5], &opts);
            assert_eq!(r.mode, PlanMode::Certified);
            assert_eq!(
                r.status,
                PlanOutcome::Infeasible,
                "sheet {t} min_cell {min_cell}: {:?}",
                r.message
            );
            assert!(r.proof);
            assert_eq!(r.exit_code(), 3);
            assert!(r.path.is_empty());
            assert!(
                r.message.as_deref().unwrap().contains("proved"),
                "{:?}",
                r.message
            );
            // The box queries ran in the sandbox and are audited.
            assert_eq!(r.audits[0].tier, TierUsed::Compiled);
            assert!(r.audits[0].box_queries > 0);
        }
    }
    // Without the sheet the door is open: found, with a proof, and the path keeps R
    // from every wall (checked here at 1 mm steps against the rectangles).
    let open = Constraint {
        object: "tripwire",
        source: "def is_in_constraints_tripwire(x, y, z):\n    return x > 100.0\n".into(),
        bbox: [0.0, 6.0, 0.0, 3.0, 0.0, 2.5],
    };
    let r = plan(&walls, &[open], [1.0, 1.5], [5.0, 1.5], &certified());
    assert_eq!(r.status, PlanOutcome::Found, "{:?}", r.message);
    assert!(r.proof);
    let worst = worst_along(&r, |x, y| {
        walls
            .iter()
            .map(|w| rect_distance(w, x, y))
            .fold(f64::INFINITY, f64::min)
    });
    assert!(worst >= R, "the path comes {worst} m from a wall");
}

fn open_door() -> Constraint {
    Constraint {
        object: "rug",
        // A rug far from the door: it only has to exist.
        source: "def is_in_constraints_rug(x, y, z):\n    return (x - 1.0) ** 2 + (y - 2.6) ** 2 < 0.04\n".into(),
        bbox: [0.8, 1.2, 2.4, 2.8, 0.0, 0.1],
    }
}

#[test]
fn doors_barely_wider_than_the_robot_are_found_or_undecided_never_infeasible() {
    for (door, must_find) in [(2.0 * R + 0.01, true), (2.0 * R + 0.001, false)] {
        let walls = room_with_door(door);
        let opts = PlanOptions {
            min_cell: 0.002,
            ..certified()
        };
        let r = plan(&walls, &[open_door()], [1.0, 1.5], [5.0, 1.5], &opts);
        let worst = || {
            worst_along(&r, |x, y| {
                let walls = walls
                    .iter()
                    .map(|w| rect_distance(w, x, y))
                    .fold(f64::INFINITY, f64::min);
                let rug = ((x - 1.0).hypot(y - 2.6) - 0.2).max(0.0);
                walls.min(rug)
            })
        };
        match r.status {
            PlanOutcome::Found => {
                assert!(r.proof);
                assert!(
                    worst() >= R,
                    "door {door}: the path comes {} m close",
                    worst()
                );
                match &r.certificate {
                    Some(PathCertificate::Proof(c)) => assert!(c.ok),
                    c => panic!("a found certified path has a proof certificate: {c:?}"),
                }
            }
            PlanOutcome::Undecided if !must_find => {
                assert!(!r.proof);
                assert_eq!(r.exit_code(), 5);
                let u = r.undecided.as_ref().expect("undecided says what is left");
                assert!(u.min_cell > 0.0 && !u.mixed_cells.is_empty());
            }
            other => panic!("door {door}: {other} ({:?})", r.message),
        }
    }
    // A door 1 cm narrower than the robot: proved infeasible once cells are small
    // enough to show that every state in the door is within R of a jamb.
    let walls = room_with_door(2.0 * R - 0.01);
    let opts = PlanOptions {
        min_cell: 0.002,
        ..certified()
    };
    let r = plan(&walls, &[open_door()], [1.0, 1.5], [5.0, 1.5], &opts);
    assert_eq!(r.status, PlanOutcome::Infeasible, "{:?}", r.message);
    assert!(r.proof);
}

#[test]
fn a_ring_around_a_free_goal_is_infeasible_and_regions_out_of_the_band_change_nothing() {
    let walls = room_with_door(1.0);
    let ring = Constraint {
        object: "ring",
        source: "import math\n\ndef is_in_constraints_ring(x, y, z):\n    d = math.hypot(x - 5.0, y - 1.5)\n    return 0.5 <= d <= 0.51\n".into(),
        bbox: [0.0, 6.0, 0.0, 3.0, 0.0, 2.5],
    };
    let r = plan(&walls, &[ring], [1.0, 1.5], [5.0, 1.5], &certified());
    assert_eq!(r.status, PlanOutcome::Infeasible, "{:?}", r.message);
    assert!(r.proof);
    // The same sheet, but only above the robot (1 m up) or below the floor clearance:
    // the robot passes under or over it, so the door stays open.
    for (z0, z1) in [(1.0, 2.0), (-1.0, 0.005)] {
        let high = Constraint {
            object: "tripwire",
            source: format!(
                "def is_in_constraints_tripwire(x, y, z):\n    return abs(x - 3.0) <= 0.001 and 1.0 <= y <= 2.0 and {z0} <= z <= {z1}\n"
            ),
            bbox: [0.0, 6.0, 0.0, 3.0, -1.0, 2.5],
        };
        let r = plan(&walls, &[high], [1.0, 1.5], [5.0, 1.5], &certified());
        assert_eq!(
            r.status,
            PlanOutcome::Found,
            "z {z0}..{z1}: {:?}",
            r.message
        );
        assert!(r.proof);
    }
}

/// Barriers made only of points where the predicate raises, each across the only way
/// to the goal, are proved infeasible: stpr counts an error as forbidden, and a box on
/// which no point returns False is Forbidden. A ZeroDivisionError on the line x = 3
/// (only a box of zero width is certain to raise), an OverflowError from `math.exp` on
/// a ring 7.5 cm wide round the goal (|d - 0.5| < 0.0375, where 1 / (d - 0.5)^2 passes
/// 709.78), and a TypeError from ordering the complex square root of a product that is
/// negative on a band 2 cm wide. None of them ever returns True. Solved by hand: each
/// set crosses the door (or surrounds the goal), so every path meets it.
#[test]
fn barriers_of_errors_are_proved_to_block() {
    let walls = room_with_door(1.0);
    let cases = [
        (
            "zerodiv",
            "def is_in_constraints_zerodiv(x, y, z):\n    return 1.0 / (x - 3.0) > 1e300\n",
        ),
        (
            "overflow",
            "import math\n\ndef is_in_constraints_overflow(x, y, z):\n    d = math.hypot(x - 5.0, y - 1.5)\n    return math.exp(1.0 / (d - 0.5) ** 2) < 0.0\n",
        ),
        (
            "complex",
            "def is_in_constraints_complex(x, y, z):\n    return ((x - 2.99) * (x - 3.01)) ** 0.5 < 0.0\n",
        ),
    ];
    for (object, source) in cases {
        let c = Constraint {
            object,
            source: source.into(),
            bbox: [0.0, 6.0, 0.0, 3.0, 0.0, 2.5],
        };
        let r = plan(&walls, &[c], [1.0, 1.5], [5.0, 1.5], &certified());
        assert_eq!(r.audits[0].tier, TierUsed::Compiled, "{object}");
        assert_eq!(
            r.status,
            PlanOutcome::Infeasible,
            "{object}: {:?}",
            r.message
        );
        assert!(r.proof, "{object}");
    }
}

/// Sectors written with `math.atan2` round an object at (3.5, 1.5): the upper-right
/// quadrant within 3 m is forbidden, raw and normalised to [0, 2 pi) with `%` as LLMs
/// write it. Every way from start (1, 1) to goal (1, 2) crosses the ray x < 3.5, y = 1.5:
/// atan2's branch cut, where cells straddle y = 0 of the arguments. Found with a proof;
/// the path keeps R from the quadrant (a superset of the sector: distance to the
/// rectangle [3.5, inf) x [1.5, inf), by hand) and from the walls.
#[test]
fn sectors_written_with_atan2_are_crossed_at_the_branch_cut() {
    let walls: Vec<Wall> = room_with_door(1.0).into_iter().take(4).collect();
    let sectors = [
        "import math\n\ndef is_in_constraints_sector(x, y, z):\n    a = math.atan2(y - 1.5, x - 3.5)\n    return math.hypot(x - 3.5, y - 1.5) < 3.0 and 0.0 <= a <= math.pi / 2\n",
        "import math\n\ndef is_in_constraints_sector(x, y, z):\n    a = (math.atan2(y - 1.5, x - 3.5) + 2 * math.pi) % (2 * math.pi)\n    return math.hypot(x - 3.5, y - 1.5) < 3.0 and a <= math.pi / 2\n",
    ];
    for source in sectors {
        let c = Constraint {
            object: "sector",
            source: source.into(),
            bbox: [0.0, 6.0, 0.0, 3.0, 0.0, 2.5],
        };
        let r = plan(&walls, &[c], [1.0, 1.0], [1.0, 2.0], &certified());
        assert_eq!(r.audits[0].tier, TierUsed::Compiled);
        assert_eq!(r.status, PlanOutcome::Found, "{source}: {:?}", r.message);
        assert!(r.proof);
        let worst = worst_along(&r, |x, y| {
            let quadrant = rect_distance(&[3.5, 1e9, 1.5, 1e9], x, y);
            walls
                .iter()
                .map(|w| rect_distance(w, x, y))
                .fold(quadrant, f64::min)
        });
        assert!(
            worst >= R,
            "the path comes {worst} m from the sector or a wall"
        );
    }
}

#[test]
fn nested_and_disjoint_regions_are_all_respected() {
    // Two disjoint disks on the straight line and a disk nested in the first.
    let walls = room_with_door(1.0);
    let disks = |name: &'static str, cx: f64, cy: f64, rad: f64| {
        Constraint {
        object: name,
        source: format!(
            "def is_in_constraints_{name}(x, y, z):\n    return (x - {cx}) ** 2 + (y - {cy}) ** 2 <= {}\n",
            rad * rad
        ),
        bbox: [cx - rad, cx + rad, cy - rad, cy + rad, 0.0, 2.5],
    }
    };
    let cs = [
        disks("a", 1.8, 1.5, 0.3),
        disks("b", 1.8, 1.5, 0.1),
        disks("c", 4.3, 1.4, 0.3),
    ];
    let r = plan(&walls, &cs, [1.0, 1.5], [5.0, 1.5], &certified());
    assert_eq!(r.status, PlanOutcome::Found, "{:?}", r.message);
    let worst = worst_along(&r, |x, y| {
        let w = walls
            .iter()
            .map(|w| rect_distance(w, x, y))
            .fold(f64::INFINITY, f64::min);
        let a = ((x - 1.8).hypot(y - 1.5) - 0.3).max(0.0);
        let c = ((x - 4.3).hypot(y - 1.4) - 0.3).max(0.0);
        w.min(a).min(c)
    });
    assert!(worst >= R, "the path comes {worst} m close");
}

#[test]
fn interpreted_predicates_fall_back_to_sampling_and_say_so() {
    let walls = room_with_door(1.0);
    // str() of a float is outside the compiled subset: this one stays interpreted.
    let odd = Constraint {
        object: "odd",
        source: "def is_in_constraints_odd(x, y, z):\n    return len(str(x)) > 100\n".into(),
        bbox: [0.0, 6.0, 0.0, 3.0, 0.0, 2.5],
    };
    let r = plan(
        &walls,
        &[odd],
        [1.0, 1.5],
        [5.0, 1.5],
        &PlanOptions::default(),
    );
    assert_eq!(r.mode, PlanMode::Sampled);
    assert!(!r.proof);
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("odd") && w.contains("not compiled")),
        "{:?}",
        r.warnings
    );
    assert!(matches!(r.certificate, Some(PathCertificate::Sampled(_))));
}

#[test]
fn rrt_star_that_runs_out_returns_the_cells_proved_path_and_says_so() {
    // One iteration cannot reach the goal: the cells' own proved path is the answer,
    // with a warning naming RRT*; with its full budget RRT*'s own path is proved.
    let walls = room_with_door(1.0);
    let rug = open_door();
    let opts = PlanOptions {
        planner: stpr::pipeline::PlannerKind::Rrtstar,
        rrt_iterations: 1,
        ..certified()
    };
    let r = plan(&walls, &[rug], [1.0, 1.5], [5.0, 1.5], &opts);
    assert_eq!(r.status, PlanOutcome::Found, "{:?}", r.message);
    assert!(r.proof);
    assert!(
        r.warnings.iter().any(|w| w.contains("RRT*")),
        "{:?}",
        r.warnings
    );
    let full = PlanOptions {
        rrt_iterations: 20_000,
        ..opts
    };
    let r = plan(&walls, &[open_door()], [1.0, 1.5], [5.0, 1.5], &full);
    assert_eq!(r.status, PlanOutcome::Found, "{:?}", r.message);
    assert!(
        r.warnings.iter().all(|w| !w.contains("RRT*")),
        "{:?}",
        r.warnings
    );
    assert!(matches!(&r.certificate, Some(PathCertificate::Proof(c)) if c.ok));
}
