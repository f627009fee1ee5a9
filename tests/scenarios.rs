//! End-to-end tests of `stpr plan` on the scenarios: the binary as a user runs it.

mod common;
use common::*;

fn plan_json(name: &str, extra: &[&str]) -> (Option<i32>, serde_json::Value) {
    let mut args = vec!["plan", name, "--json"];
    args.extend_from_slice(extra);
    let o = stpr(&args);
    let j = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    });
    (o.status.code(), j)
}

#[test]
fn s1_and_s3_report_that_no_valid_path_exists() {
    let (code, j) = plan_json(&scen("s1_camera.toml"), &[]);
    assert_eq!(code, Some(3));
    assert_eq!(j["status"], "infeasible", "{}", j["message"]);
    assert_eq!(j["success"], true);
    assert!(j["path"].as_array().unwrap().is_empty());
    // S3: the goal itself is in the kitchen, so it is refused before any search.
    let (code, j) = plan_json(&scen("s3_raccoon.toml"), &[]);
    assert_eq!(code, Some(3));
    assert_eq!(j["status"], "invalid_goal");
    assert!(j["message"].as_str().unwrap().contains("kitchen"));
    // Sampled, RRT* cannot prove it, so it must say that it found nothing, not that
    // nothing exists; and it must not report a path either.
    let (code, j) = plan_json(
        &scen("s1_camera.toml"),
        &["--planner", "rrtstar", "--sampling", "random"],
    );
    assert_eq!(code, Some(5), "{}", j["message"]);
    assert_eq!(j["status"], "no_path_within_budget");
    assert!(j["message"].as_str().unwrap().contains("proves nothing"));
    assert!(j["path"].as_array().unwrap().is_empty());
    assert_eq!(
        j["success"], true,
        "the paper counts a reported absence as success"
    );
}

#[test]
fn s1_to_s4_and_the_turtlebot3_house_are_answered_with_proofs() {
    // The default mode: every predicate compiled, so the answers are proofs.
    for (s, want, code) in [
        ("s1_camera.toml", "infeasible", 3),
        ("s2_hole.toml", "found", 0),
        ("s3_raccoon.toml", "invalid_goal", 3),
        ("s4_fireplace.toml", "found", 0),
        ("tb3_house_wet_floor.toml", "infeasible", 3),
    ] {
        let (got, j) = plan_json(&scen(s), &[]);
        assert_eq!(j["mode"], "certified", "{s}: {}", j["warnings"]);
        assert_eq!(j["status"], want, "{s}: {}", j["message"]);
        assert_eq!(got, Some(code), "{s}");
        assert_eq!(j["proof"], true, "{s}");
        assert_eq!(j["success"], true, "{s}");
        assert!(j["cells"]["box_queries"].as_u64().unwrap() > 0, "{s}");
        for a in j["audits"].as_array().unwrap() {
            assert_eq!(a["tier"], "compiled", "{s}");
            assert!(a["box_queries"].as_u64().unwrap() > 0, "{s}");
        }
        if want == "found" {
            assert_eq!(j["certificate"]["kind"], "proof", "{s}");
            assert_eq!(j["certificate"]["ok"], true, "{s}");
            assert!(j["path"].as_array().unwrap().len() >= 2);
        } else {
            assert!(j["path"].as_array().unwrap().is_empty(), "{s}");
        }
    }
    // The detour of S4 is much longer than the straight line through the hot door.
    let (_, j) = plan_json(&scen("s4_fireplace.toml"), &[]);
    assert!(j["length"].as_f64().unwrap() > 10.0);
    // RRT* grows inside the FREE cells: its path is proved too, and on S1 the cells
    // prove what RRT* alone never could.
    let (code, j) = plan_json(&scen("s2_hole.toml"), &["--planner", "rrtstar"]);
    assert_eq!(code, Some(0), "{}", j["message"]);
    assert_eq!(j["proof"], true);
    assert_eq!(j["certificate"]["kind"], "proof");
    let (code, j) = plan_json(&scen("s1_camera.toml"), &["--planner", "rrtstar"]);
    assert_eq!(code, Some(3), "{}", j["message"]);
    assert_eq!(j["status"], "infeasible");
    assert_eq!(j["proof"], true);
}

#[test]
fn s2_and_s4_are_found_and_certified() {
    for s in ["s2_hole.toml", "s4_fireplace.toml"] {
        let (code, j) = plan_json(&scen(s), &["--sampling", "random"]);
        assert_eq!(j["mode"], "sampled");
        assert_eq!(j["proof"], false);
        assert_eq!(j["certificate"]["kind"], "sampled");
        assert_eq!(code, Some(0), "{s}: {}", j["message"]);
        assert_eq!(j["status"], "found");
        assert_eq!(j["certificate"]["ok"], true);
        assert!(j["certificate"]["checked_points"].as_u64().unwrap() > 1000);
        assert_eq!(j["success"], true);
        let path = j["path"].as_array().unwrap();
        assert!(path.len() > 10 && path[0].as_array().unwrap().len() == 3);
        assert!(j["length"].as_f64().unwrap() > 5.0);
        for t in [
            "prompting",
            "sampling",
            "planning",
            "certification",
            "total",
        ] {
            assert!(j["timings"][t].as_f64().is_some(), "timing {t}");
        }
        let audit = &j["audits"][0];
        assert!(audit["function"]
            .as_str()
            .unwrap()
            .starts_with("is_in_constraints_"));
        assert_eq!(audit["outcome"], "ok");
        assert!(audit["points"].as_u64().unwrap() > 1000);
        assert_eq!(j["clouds"][0]["points"], 1000);
    }
    let (_, j) = plan_json(&scen("s4_fireplace.toml"), &["--sampling", "random"]);
    assert!(j["length"].as_f64().unwrap() > 10.0);
    let (code, j) = plan_json(
        &scen("s2_hole.toml"),
        &["--planner", "rrtstar", "--seed", "1"],
    );
    assert_eq!(code, Some(0), "{}", j["message"]);
    assert_eq!(j["certificate"]["ok"], true);
}

#[test]
fn vanilla_astar_violates_and_the_certificate_says_so() {
    for (s, object) in [("s2_hole.toml", "hole"), ("s4_fireplace.toml", "fireplace")] {
        let (code, j) = plan_json(&scen(s), &["--no-constraints"]);
        assert_eq!(code, Some(4), "{s}");
        assert_eq!(j["status"], "uncertified");
        assert_eq!(j["vanilla"], true);
        assert_eq!(j["certificate"]["ok"], false);
        assert_eq!(j["success"], false);
        assert_eq!(j["certificate"]["violations"][0]["object"], object);
        assert!(j["message"]
            .as_str()
            .unwrap()
            .contains(&format!("forbidden points of '{object}'")));
    }
}

#[test]
fn sparse_clouds_are_refined_until_the_certificate_holds() {
    // With K = 20 the hole's cloud has gaps; whatever is returned must still be certified.
    let (code, j) = plan_json(
        &scen("s2_hole.toml"),
        &["--sampling", "random", "--k", "20", "--seed", "3"],
    );
    assert_eq!(code, Some(0), "{}", j["message"]);
    assert_eq!(j["certificate"]["ok"], true);
    assert!(
        j["refinements"].as_u64().unwrap() >= 1,
        "K = 20 should need a refinement: {}",
        j["refinements"]
    );
    assert!(j["clouds"][0]["added_by_refinement"].as_u64().unwrap() > 0);
}

#[test]
fn a_path_whose_certificate_still_fails_is_uncertified_not_found() {
    // The same sparse cloud with no refinement allowed: the first path fails its
    // certificate, and an STPR run must say so with its own status and exit code.
    let (code, j) = plan_json(
        &scen("s2_hole.toml"),
        &[
            "--sampling",
            "random",
            "--k",
            "20",
            "--seed",
            "3",
            "--max-refinements",
            "0",
        ],
    );
    assert_eq!(code, Some(4), "{}", j["message"]);
    assert_eq!(j["status"], "uncertified");
    assert_eq!(j["vanilla"], false);
    assert_eq!(j["success"], false);
    assert_eq!(j["certificate"]["ok"], false);
    assert!(
        !j["path"].as_array().unwrap().is_empty(),
        "reported with its path"
    );
    assert!(j["message"]
        .as_str()
        .unwrap()
        .contains("certificate failed"));
    // The human-readable line says the same word.
    let o = stpr(&[
        "plan",
        &scen("s2_hole.toml"),
        "--sampling",
        "random",
        "--k",
        "20",
        "--seed",
        "3",
        "--max-refinements",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(4));
    assert!(text(&o).contains("uncertified"), "{}", text(&o));
}

#[test]
fn the_turtlebot3_house_works_as_a_scenario_world() {
    let (code, j) = plan_json(&scen("tb3_house_wet_floor.toml"), &[]);
    assert_eq!(code, Some(3));
    assert_eq!(j["status"], "infeasible");
    assert_eq!(j["static_shapes"], 108);
    let (code, j) = plan_json(&scen("tb3_house_wet_floor.toml"), &["--no-constraints"]);
    assert_eq!(code, Some(4));
    assert_eq!(j["status"], "uncertified");
    assert_eq!(j["certificate"]["violations"][0]["object"], "wet_floor");
}

#[test]
fn a_scenario_with_a_mistake_names_the_file_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(scen("s2_hole.toml")).unwrap();
    let bad = dir.path().join("broken.toml");
    std::fs::write(
        &bad,
        text.replace("robot_radius = 0.22", "robot_radius = -0.22"),
    )
    .unwrap();
    let o = stpr(&["plan", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("broken.toml") && e.contains("robot_radius"),
        "{e}"
    );
    std::fs::write(&bad, text.replace("goal = [", "gaol = [")).unwrap();
    let e = String::from_utf8_lossy(&stpr(&["plan", bad.to_str().unwrap()]).stderr).into_owned();
    assert!(
        e.contains("broken.toml") && (e.contains("gaol") || e.contains("goal")),
        "{e}"
    );
}

/// In certified mode the plot shows the proof: FREE and BLOCKED cells shaded, the
/// static shapes' footprints, and the path in the certified colour (plotters writes
/// colours as hex in SVG).
#[test]
fn certified_plots_show_the_cells_and_the_certified_path() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("p.svg");
    let o = stpr(&[
        "plan",
        &scen("s4_fireplace.toml"),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let svg = std::fs::read_to_string(&plot).unwrap().to_lowercase();
    for (what, colour) in [
        ("free cells", "#d6f0d6"),
        ("blocked cells", "#f2c8c8"),
        ("the certified path", "#e66e00"),
        ("static shapes", "#6e6e6e"),
    ] {
        assert!(svg.contains(colour), "no {what} ({colour}) in the plot");
    }
}

#[test]
fn exports_and_plots_are_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let plot = dir.path().join("p.svg");
    let o = stpr(&[
        "plan",
        &scen("s4_fireplace.toml"),
        "--sampling",
        "random",
        "--out",
        out.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0));
    let png = std::fs::read(out.join("plot.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
    let yaml = std::fs::read_to_string(out.join("path.yaml")).unwrap();
    assert!(
        yaml.starts_with("header:\n  frame_id: map\nposes:\n") && yaml.contains("orientation:")
    );
    let path: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("path.json")).unwrap()).unwrap();
    assert!(path["poses"].as_array().unwrap().len() > 10);
    let pgm = std::fs::read(out.join("keepout.pgm")).unwrap();
    assert!(pgm.starts_with(b"P5\n"));
    // The keepout mask marks the hot zone (0) and leaves most of the house free (254).
    let body = &pgm[pgm.len() - 242 * 162..];
    let keepout = body.iter().filter(|&&b| b == 0).count();
    assert!(
        keepout > 500 && keepout < body.len() / 10,
        "{keepout} keepout cells"
    );
    assert!(std::fs::read_to_string(out.join("keepout.yaml"))
        .unwrap()
        .contains("image: keepout.pgm"));
    let pcd = std::fs::read_to_string(out.join("constraints.pcd")).unwrap();
    assert!(pcd.contains("POINTS 1000\n"));
    assert!(std::fs::read_to_string(out.join("static.ply"))
        .unwrap()
        .starts_with("ply\n"));
}

#[test]
fn lattice_sampling_plans_with_its_covering_margin() {
    let (code, j) = plan_json(&scen("s2_hole.toml"), &["--lattice", "0.05"]);
    assert_eq!(code, Some(0), "{}", j["message"]);
    assert_eq!(j["certificate"]["ok"], true);
    // A 5 cm lattice over the hole's opening: about pi 0.5^2 / 0.05^2 = 314 nodes per
    // layer; the cylinder's band (0.01 to 0.141 m, plus the lattice margin) holds 3
    // layers, the sphere's (0.1 +- 0.245 m) 9 of the hole's.
    let pts = j["clouds"][0]["points"].as_u64().unwrap();
    assert!((600..1300).contains(&pts), "{pts} lattice points");
    let (_, j) = plan_json(
        &scen("s2_hole.toml"),
        &["--lattice", "0.05", "--body", "sphere"],
    );
    assert_eq!(j["certificate"]["ok"], true);
    let sphere_pts = j["clouds"][0]["points"].as_u64().unwrap();
    assert!(
        sphere_pts > 2 * pts,
        "{sphere_pts} lattice points for the sphere"
    );
    assert!(j["warnings"].as_array().unwrap().is_empty());
    let o = stpr(&["plan", &scen("s2_hole.toml"), "--lattice=0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("--lattice"));
}

#[test]
fn the_outcomes_hold_under_both_body_models() {
    // The upright cylinder (the default) and the paper's sphere: S1-S4 and the
    // TurtleBot3 scenario keep their expected outcomes under both.
    for (s, want) in [
        ("s1_camera.toml", "infeasible"),
        ("s2_hole.toml", "found"),
        ("s3_raccoon.toml", "invalid_goal"),
        ("s4_fireplace.toml", "found"),
        ("tb3_house_wet_floor.toml", "infeasible"),
    ] {
        for body in ["cylinder", "sphere"] {
            let (_, j) = plan_json(&scen(s), &["--body", body]);
            assert_eq!(j["status"], want, "{s} with the {body}: {}", j["message"]);
            assert_eq!(j["body"]["type"], body);
            assert_eq!(j["success"], true, "{s} with the {body}");
        }
    }
}

#[test]
fn the_aws_house_is_plannable_with_its_meshes_and_the_robot_body() {
    // Route waypoint 5 to 6 of the AWS RoboMaker small house, every collision a mesh.
    let s = scen("aws_house_carpet.toml");
    let (code, j) = plan_json(&s, &[]);
    assert_eq!(code, Some(0), "{}", j["message"]);
    assert_eq!(j["status"], "found");
    assert_eq!(j["static_shapes"], 87);
    assert_eq!(j["body"]["type"], "cylinder");
    // The straight way crosses the carpet: the vanilla baseline's path fails.
    let (code, j) = plan_json(&s, &["--no-constraints"]);
    assert_eq!(code, Some(4));
    assert_eq!(j["certificate"]["violations"][0]["object"], "carpet");
    // The paper's sphere at the planning height touches the floor mesh everywhere.
    let (code, j) = plan_json(&s, &["--body", "sphere"]);
    assert_eq!(code, Some(3));
    assert_eq!(j["status"], "invalid_start");
    assert!(j["message"].as_str().unwrap().contains("FloorB_01"));
}

/// Smallest horizontal clearance along a report's path (1 mm steps) from the heat zone
/// of tb3_house_fireplace (a disk of 0.42 m at (0.662, -0.175)) and from every static
/// shape that reaches the robot's band. A shape whose world box is farther than R
/// counts by that box; a nearer one by its exact 3D distance (parry's) at heights
/// every 1 cm across the band: a shape point at height z within 5 mm of a sample and
/// horizontal distance h gives a 3D distance of at most sqrt(h^2 + 0.005^2), so
/// sqrt(d_min^2 - 0.005^2) bounds h from below.
fn fireplace_clearance(j: &serde_json::Value) -> f64 {
    let (s, world) = stpr::scenario::Scenario::load_with_world(std::path::Path::new(&scen(
        "tb3_house_fireplace.toml",
    )))
    .unwrap();
    let (z0, z1) = (s.robot_floor_clearance, s.robot_height);
    let shapes: Vec<_> = world
        .collisions
        .iter()
        .map(|c| (c.shape.aabb(), &c.shape))
        .filter(|(b, _)| b.max.z >= z0 && b.min.z <= z1)
        .collect();
    let heights: Vec<f64> = (0..=14).map(|k| (z0 + 0.01 * k as f64).min(z1)).collect();
    let path: Vec<[f64; 2]> = j["path"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect();
    let mut worst = f64::INFINITY;
    for w in path.windows(2) {
        let n = ((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) / 0.001)
            .ceil()
            .max(1.0) as usize;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            );
            let heat = (x - 0.662).hypot(y + 0.175) - 0.42;
            let wall = shapes
                .iter()
                .map(|(b, shape)| {
                    let dx = (b.min.x - x).max(x - b.max.x).max(0.0);
                    let dy = (b.min.y - y).max(y - b.max.y).max(0.0);
                    let boxed = dx.hypot(dy);
                    if boxed >= 0.2 {
                        return boxed;
                    }
                    let d = heights
                        .iter()
                        .map(|&z| shape.distance(&stpr_planner::geometry::Point::new(x, y, z)))
                        .fold(f64::INFINITY, f64::min);
                    (d * d - 0.005 * 0.005).max(0.0).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            worst = worst.min(heat).min(wall);
        }
    }
    worst
}

#[test]
fn the_passage_past_the_lit_fireplace_is_proved_whatever_k_or_the_cell_size() {
    // 0.48 m between the heat zone and the door jamb, robot radius 0.2.
    let s = scen("tb3_house_fireplace.toml");
    for extra in [
        &[][..],
        &["--min-cell", "0.005"],
        &["--k", "10000"],
        &["--planner", "rrtstar"],
    ] {
        let (code, j) = plan_json(&s, extra);
        assert_eq!(code, Some(0), "{extra:?}: {}", j["message"]);
        assert_eq!(j["status"], "found");
        assert_eq!(j["proof"], true);
        let c = fireplace_clearance(&j);
        assert!(c >= 0.2, "{extra:?}: the path comes {c} m close");
    }
    // The paper's sampled method with the same predicate calls the passage closed: its
    // "infeasible" holds for its lattice and inflated check radius only, and the report
    // says so (no proof).
    let (code, j) = plan_json(&s, &["--sampling", "random"]);
    assert_eq!(code, Some(3));
    assert_eq!(j["status"], "infeasible");
    assert_eq!(j["proof"], false);
    assert!(j["message"].as_str().unwrap().contains("lattice"));
}
