//! Mesh worlds built here from small OBJ, STL and COLLADA files: doors in a wall mesh,
//! a table to drive under, a floor, broken files, and every format against its box.

use std::fmt::Write as _;
use std::path::Path;

use stpr_planner::astar::{self, Connectivity, GridProblem};
use stpr_planner::body::Body;
use stpr_planner::geometry::{pose_xyz_rpy, Aabb, Point, Vector};
use stpr_planner::shape::Shape;
use stpr_planner::status::PlanStatus;
use stpr_planner::validity::ClearanceChecker;
use stpr_planner::world::{load_world, ModelPath, World};

/// An axis-aligned box `[x0,x1] x [y0,y1] x [z0,z1]` as 12 triangles; `open` leaves out
/// the bottom face (as the AWS house walls do).
fn box_tris(b: [f64; 6], open: bool) -> Vec<[[f64; 3]; 3]> {
    let c = |i: usize| [b[i & 1], b[2 + ((i >> 1) & 1)], b[4 + ((i >> 2) & 1)]];
    let quads = [
        ([0, 2, 3, 1], true),  // bottom
        ([4, 5, 7, 6], false), // top
        ([0, 1, 5, 4], false),
        ([2, 6, 7, 3], false),
        ([0, 4, 6, 2], false),
        ([1, 3, 7, 5], false),
    ];
    let mut out = Vec::new();
    for (q, bottom) in quads {
        if open && bottom {
            continue;
        }
        out.push([c(q[0]), c(q[1]), c(q[2])]);
        out.push([c(q[0]), c(q[2]), c(q[3])]);
    }
    out
}

fn obj(tris: &[[[f64; 3]; 3]]) -> String {
    let mut s = String::new();
    for t in tris {
        for v in t {
            writeln!(s, "v {} {} {}", v[0], v[1], v[2]).unwrap();
        }
    }
    for i in 0..tris.len() {
        writeln!(s, "f {} {} {}", 3 * i + 1, 3 * i + 2, 3 * i + 3).unwrap();
    }
    s
}

fn stl_ascii(tris: &[[[f64; 3]; 3]]) -> String {
    let mut s = String::from("solid test\n");
    for t in tris {
        s.push_str("facet normal 0 0 0\nouter loop\n");
        for v in t {
            writeln!(s, "vertex {} {} {}", v[0], v[1], v[2]).unwrap();
        }
        s.push_str("endloop\nendfacet\n");
    }
    s.push_str("endsolid test\n");
    s
}

fn stl_binary(tris: &[[[f64; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend((tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend([0f32; 3].iter().flat_map(|x| x.to_le_bytes()));
        for v in t {
            b.extend(v.iter().flat_map(|&x| (x as f32).to_le_bytes()));
        }
        b.extend(0u16.to_le_bytes());
    }
    b
}

/// A world with one mesh collision per (name, file), each at the identity pose.
fn world_with(dir: &Path, meshes: &[(&str, &str)]) -> World {
    let mut models = String::new();
    for (name, file) in meshes {
        write!(
            models,
            "<model name='{name}'><static>1</static><link name='l'><collision name='c'><geometry>\
             <mesh><uri>{file}</uri></mesh></geometry></collision></link></model>"
        )
        .unwrap();
    }
    let f = dir.join("w.sdf");
    std::fs::write(
        &f,
        format!("<sdf version='1.6'><world name='w'>{models}</world></sdf>"),
    )
    .unwrap();
    load_world(&f, &ModelPath::default()).unwrap()
}

fn checker(w: &World, body: Body, step: f64, bounds: Aabb) -> ClearanceChecker {
    let mut c = ClearanceChecker::with_body(body, step).with_bounds(bounds);
    for col in &w.collisions {
        c.add_shape(col.name.clone(), col.shape.clone());
    }
    c
}

fn waffle() -> (Body, f64) {
    (Body::waffle(), stpr_planner::body::WAFFLE_RADIUS)
}

/// Two walls along x = 0, one mesh, with a gap of `gap` around y = 0.
fn door_world(dir: &Path, gap: f64) -> World {
    let mut tris = box_tris([-0.05, 0.05, -3.0, -gap / 2.0, 0.0, 2.0], true);
    tris.extend(box_tris([-0.05, 0.05, gap / 2.0, 3.0, 0.0, 2.0], true));
    std::fs::write(dir.join("walls.obj"), obj(&tris)).unwrap();
    world_with(dir, &[("walls", "walls.obj")])
}

fn crossing(resolution: f64) -> GridProblem {
    GridProblem {
        start: Point::new(-1.0, 0.0, 0.1),
        goal: Point::new(1.0, 0.0, 0.1),
        goal_tolerance: resolution,
        resolution,
        bounds: Aabb::from_bounds([-1.5, 1.5, -3.0, 3.0, 0.0, 0.2]),
        connectivity: Connectivity::Eight,
        time_budget: None,
    }
}

#[test]
fn a_door_between_two_wall_components_opens_only_when_wider_than_the_robot() {
    let (body, r) = waffle();
    let dir = tempfile::tempdir().unwrap();
    let step = 0.01;
    let problem = crossing(0.01);
    // 2R + 2 cm: the centre keeps R + 1 cm from both jambs, more than R + step/2.
    let w = door_world(dir.path(), 2.0 * r + 0.02);
    assert_eq!(w.collisions[0].shape.triangle_count(), Some(20));
    let c = checker(&w, body, step, problem.bounds);
    let PlanStatus::Found(plan) = astar::plan(&problem, &c) else {
        panic!("no path through a door 2R + 2 cm wide")
    };
    assert!(plan.length < 2.05, "{}", plan.length);
    for p in &plan.path {
        // The jambs are at |y| = R + 0.01 beyond x in [-0.05, 0.05].
        if p.x.abs() <= 0.05 + r {
            assert!(p.y.abs() <= 0.01 + 1e-9, "{p}");
        }
    }
    // 2R - 2 cm: proved impassable (the walls meet the map's edge at y = +-3).
    let w = door_world(dir.path(), 2.0 * r - 0.02);
    let c = checker(&w, body, step, problem.bounds);
    assert_eq!(astar::plan(&problem, &c).name(), "infeasible");
}

/// A table: top 1 x 1 m at z 0.60..0.65, four 5 cm legs, as one closed STL mesh.
fn table_tris() -> Vec<[[f64; 3]; 3]> {
    let mut t = box_tris([-0.5, 0.5, -0.5, 0.5, 0.6, 0.65], false);
    for (x, y) in [(-0.45, -0.45), (0.45, -0.45), (-0.45, 0.45), (0.45, 0.45)] {
        t.extend(box_tris(
            [x - 0.025, x + 0.025, y - 0.025, y + 0.025, 0.0, 0.6],
            false,
        ));
    }
    t
}

#[test]
fn the_waffle_drives_under_a_table_but_not_through_its_legs() {
    let (body, r) = waffle();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("table.stl"), stl_ascii(&table_tris())).unwrap();
    let w = world_with(dir.path(), &[("table", "table.stl")]);
    let problem = crossing(0.02);
    let c = checker(&w, body, 0.02, problem.bounds);
    let PlanStatus::Found(plan) = astar::plan(&problem, &c) else {
        panic!("no path under the table")
    };
    // Straight under the top, between the legs (0.85 m apart inside).
    assert!(plan.length < 2.0 + 1e-6, "{}", plan.length);
    assert!(plan.path.iter().any(|p| p.x.abs() < 0.3 && p.y.abs() < 0.1));
    // A leg blocks: its centre and anything within R of its side.
    assert!(c.conflict(&Point::new(0.45, 0.45, 0.1)).is_some());
    assert!(c
        .conflict(&Point::new(0.45 + 0.025 + r - 0.01, 0.45, 0.1))
        .is_some());
    assert_eq!(
        c.conflict(&Point::new(0.45 + 0.025 + r + 0.02, 0.45, 0.1)),
        None
    );
    // A robot taller than the table top cannot pass under it: it goes around.
    let tall = Body::Cylinder {
        radius: r,
        z_min: 0.01,
        z_max: 0.7,
    };
    let c = checker(&w, tall, 0.02, problem.bounds);
    let PlanStatus::Found(around) = astar::plan(&problem, &c) else {
        panic!()
    };
    assert!(around.length > 2.2, "{}", around.length);
    assert!(
        c.conflict(&Point::new(0.0, 0.0, 0.1)).is_some(),
        "the top is solid"
    );
}

#[test]
fn a_floor_below_the_band_does_not_block_but_does_block_the_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let floor = box_tris([-5.0, 5.0, -5.0, 5.0, -0.04, 0.0], false);
    std::fs::write(dir.path().join("floor.obj"), obj(&floor)).unwrap();
    let w = world_with(dir.path(), &[("floor", "floor.obj")]);
    let bounds = Aabb::from_bounds([-5.0, 5.0, -5.0, 5.0, -1.0, 1.0]);
    let p = Point::new(1.0, 2.0, 0.1);
    let c = checker(&w, Body::waffle(), 0.05, bounds);
    assert_eq!(c.conflict(&p), None);
    assert_eq!(c.clearance(&p), f64::INFINITY);
    // The paper's sphere of R = 0.2 at height 0.1 reaches 0.1 below the floor's top.
    let s = checker(&w, Body::Sphere { radius: 0.2 }, 0.05, bounds);
    assert_eq!(s.conflict(&p), Some("floor::l::c"));
    assert!((s.clearance(&p) - 0.1).abs() < 1e-12);
    // Inside the (closed) slab the distance is 0, not the 2 cm to its surface.
    assert_eq!(
        w.collisions[0].shape.distance(&Point::new(0.0, 0.0, -0.02)),
        0.0
    );
}

#[test]
fn a_point_inside_a_thick_closed_mesh_is_blocked() {
    // A bed 2 x 1.5 x 0.5 m: from its middle the surface is 0.25 m or more away in 3D
    // and 0.75 m horizontally, yet the robot would be inside it.
    let dir = tempfile::tempdir().unwrap();
    let bed = box_tris([0.0, 2.0, 0.0, 1.5, 0.0, 0.5], false);
    std::fs::write(dir.path().join("bed.obj"), obj(&bed)).unwrap();
    let w = world_with(dir.path(), &[("bed", "bed.obj")]);
    let bounds = Aabb::from_bounds([-5.0, 5.0, -5.0, 5.0, -1.0, 1.0]);
    let mid = Point::new(1.0, 0.75, 0.1);
    for body in [Body::waffle(), Body::Sphere { radius: 0.2 }] {
        let c = checker(&w, body, 0.05, bounds);
        assert_eq!(c.conflict(&mid), Some("bed::l::c"), "{body:?}");
        assert_eq!(c.clearance(&mid), 0.0, "{body:?}");
    }
}

#[test]
fn missing_and_unreadable_mesh_files_are_named_warnings() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("junk.stl"), "this is not an STL file").unwrap();
    std::fs::write(
        dir.path().join("junk.dae"),
        "<COLLADA><library_geometries/></COLLADA>",
    )
    .unwrap();
    std::fs::write(dir.path().join("model.fbx"), "x").unwrap();
    let w = world_with(
        dir.path(),
        &[
            ("gone", "gone.obj"),
            ("junk", "junk.stl"),
            ("empty", "junk.dae"),
            ("fbx", "model.fbx"),
        ],
    );
    assert!(w.collisions.is_empty());
    assert_eq!(w.warnings.len(), 4, "{:#?}", w.warnings);
    assert!(w.warnings[0].contains("gone::l::c") && w.warnings[0].contains("'gone.obj' not found"));
    assert!(
        w.warnings[1].contains("junk::l::c")
            && w.warnings[1].contains("junk.stl")
            && w.warnings[1].contains("unreadable")
    );
    assert!(w.warnings[2].contains("junk.dae") && w.warnings[2].contains("no mesh geometry"));
    assert!(
        w.warnings[3].contains("'.fbx' is not supported"),
        "{}",
        w.warnings[3]
    );
}

/// The same box as COLLADA in centimetres with a node matrix, Y up: a quad polylist.
fn collada_box(b: [f64; 6]) -> String {
    // Y up: a file point (x, y, z) is the world point (x, -z, y), so the world corner
    // (x, y, z) is written (x, z, -y). The node scales by 100 and the unit is 1 cm, so
    // the numbers stay in metres.
    let c = |i: usize| [b[i & 1], b[2 + ((i >> 1) & 1)], b[4 + ((i >> 2) & 1)]];
    let mut pos = String::new();
    for i in 0..8 {
        let v = c(i);
        write!(pos, "{} {} {} ", v[0], v[2], -v[1]).unwrap();
    }
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let p: Vec<String> = quads.iter().flatten().map(|i| format!("{i} 0")).collect();
    format!(
        r##"<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<asset><unit meter="0.01" name="centimeter"/><up_axis>Y_UP</up_axis></asset>
<library_geometries><geometry id="g"><mesh>
<source id="pos"><float_array id="pa" count="24">{pos}</float_array><technique_common><accessor source="#pa" count="8" stride="3"/></technique_common></source>
<source id="nrm"><float_array id="na" count="3">0 0 1</float_array></source>
<vertices id="v"><input semantic="POSITION" source="#pos"/></vertices>
<polylist count="6"><input semantic="VERTEX" offset="0" source="#v"/><input semantic="NORMAL" offset="1" source="#nrm"/><vcount>4 4 4 4 4 4</vcount><p>{}</p></polylist>
</mesh></geometry></library_geometries>
<library_visual_scenes><visual_scene id="s"><node id="n"><matrix>100 0 0 0 0 100 0 0 0 0 100 0 0 0 0 1</matrix><instance_geometry url="#g"/></node></visual_scene></library_visual_scenes>
</COLLADA>"##,
        p.join(" ")
    )
}

#[test]
fn stl_obj_and_collada_give_the_distances_of_the_box_they_describe() {
    let b = [0.5, 1.25, -0.75, 0.5, 0.0, 0.25];
    let tris = box_tris(b, false);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.stl"), stl_ascii(&tris)).unwrap();
    std::fs::write(dir.path().join("b.stl"), stl_binary(&tris)).unwrap();
    std::fs::write(dir.path().join("c.obj"), obj(&tris)).unwrap();
    std::fs::write(dir.path().join("d.dae"), collada_box(b)).unwrap();
    let w = world_with(
        dir.path(),
        &[
            ("ascii", "a.stl"),
            ("binary", "b.stl"),
            ("obj", "c.obj"),
            ("dae", "d.dae"),
        ],
    );
    assert_eq!(w.collisions.len(), 4, "{:#?}", w.warnings);
    let exact = Shape::Box {
        pose: pose_xyz_rpy(0.875, -0.125, 0.125, 0.0, 0.0, 0.0),
        size: Vector::new(0.75, 1.25, 0.25),
    };
    let bounds = Aabb::from_bounds([-3.0, 3.0, -3.0, 3.0, -1.0, 1.0]);
    let band = Body::Cylinder {
        radius: 0.1,
        z_min: 0.1,
        z_max: 0.2,
    };
    let mut reference = ClearanceChecker::with_body(band, 0.05);
    reference.add_shape("box", exact.clone());
    for col in &w.collisions {
        assert_eq!(col.shape.triangle_count(), Some(12), "{}", col.name);
        let mut c = ClearanceChecker::with_body(band, 0.05).with_bounds(bounds);
        c.add_shape(col.name.clone(), col.shape.clone());
        for i in 0..400 {
            // A spiral of points in and around the box.
            let a = i as f64 * 0.37;
            let rad = 0.02 * i as f64 / 4.0;
            let p = Point::new(
                0.875 + rad * a.cos(),
                -0.125 + rad * a.sin(),
                -0.3 + 0.003 * i as f64,
            );
            let (got, want) = (col.shape.distance(&p), exact.distance(&p));
            assert!(
                (got - want).abs() < 1e-6,
                "{}: 3D {got} vs {want} at {p}",
                col.name
            );
            let (got, want) = (c.clearance(&p), reference.clearance(&p));
            assert!(
                (got - want).abs() < 1e-6,
                "{}: horizontal {got} vs {want} at {p}",
                col.name
            );
        }
    }
}

#[test]
fn a_mesh_placed_twice_is_read_once_and_placed_at_both_poses() {
    let dir = tempfile::tempdir().unwrap();
    let bin = box_tris([-0.2, 0.2, -0.2, 0.2, 0.0, 0.7], true);
    std::fs::write(dir.path().join("bin.obj"), obj(&bin)).unwrap();
    let model = |name: &str, x: f64, y: f64| {
        format!(
            "<model name='{name}'><static>1</static><pose>{x} {y} 0 0 0 0</pose><link name='l'>\
             <collision name='c'><geometry><mesh><uri>bin.obj</uri></mesh></geometry>\
             </collision></link></model>"
        )
    };
    let f = dir.path().join("w.sdf");
    std::fs::write(
        &f,
        format!(
            "<sdf version='1.6'><world name='w'>{}{}</world></sdf>",
            model("a", 1.0, 2.0),
            model("b", -3.0, 0.5)
        ),
    )
    .unwrap();
    let w = load_world(&f, &ModelPath::default()).unwrap();
    let centres: Vec<(f64, f64)> = w
        .collisions
        .iter()
        .map(|c| {
            let b = c.aabb;
            (0.5 * (b.min.x + b.max.x), 0.5 * (b.min.y + b.max.y))
        })
        .collect();
    assert_eq!(centres.len(), 2);
    for (got, want) in centres.iter().zip([(1.0, 2.0), (-3.0, 0.5)]) {
        assert!(
            (got.0 - want.0).abs() < 1e-9 && (got.1 - want.1).abs() < 1e-9,
            "{got:?}"
        );
    }
    let reads = w.sources.iter().filter(|p| p.ends_with("bin.obj")).count();
    assert_eq!(reads, 1, "{:?}", w.sources);
}
