//! The real Gazebo worlds in ../shared/data/worlds load with the documented counts.

use stpr_planner::world::{load_world, ModelPath};
use stpr_testkit::shared::world as data;

#[test]
fn turtlebot3_house_has_108_collisions() {
    let file = data("turtlebot3_house/turtlebot3_gazebo/worlds/turtlebot3_house.world");
    let w = load_world(&file, &ModelPath::for_file(&file, &[])).unwrap();
    assert_eq!(w.collisions.len(), 108, "{:#?}", w.warnings);
    assert_eq!(
        (w.count("box"), w.count("cylinder"), w.count("mesh")),
        (100, 4, 4)
    );
    // The two Fuel includes (ground plane, sun) cannot be fetched offline: warned, not fatal.
    assert_eq!(
        w.warnings
            .iter()
            .filter(|m| m.contains("fuel.gazebosim.org"))
            .count(),
        2,
        "{:#?}",
        w.warnings
    );
    let b = w.bounds().unwrap().bounds();
    let want = [-7.575, 7.577, -5.35, 5.35, 0.0, 2.5];
    for (got, want) in b.iter().zip(want) {
        assert!((got - want).abs() < 0.01, "extent {b:?}");
    }
    // Wall_101 is at -0.05 3.1 0 yaw -90deg; its collision box is centred at half height.
    let wall = w
        .collisions
        .iter()
        .find(|c| c.name.contains("Wall_101"))
        .unwrap();
    assert!(
        (wall.aabb.center().x + 0.05).abs() < 0.2 && (wall.aabb.center().y - 3.1).abs() < 2.0,
        "{:?}",
        wall.aabb
    );
    // Five lintels above doorways: boxes from 2.0 to 2.5 m.
    let lintels = w
        .collisions
        .iter()
        .filter(|c| c.shape.kind() == "box" && c.aabb.min.z > 1.9 && c.aabb.max.z <= 2.51)
        .count();
    assert_eq!(lintels, 5);
    // table_marble has a model z of 0.648; its mesh box must sit above the floor.
    let marble = w
        .collisions
        .iter()
        .find(|c| c.name.contains("table_marble"))
        .unwrap();
    assert!(
        marble.aabb.min.z > -0.01 && marble.aabb.max.z > 0.6,
        "{:?}",
        marble.aabb
    );
    // Names are scoped like Gazebo's.
    assert!(w
        .collisions
        .iter()
        .any(|c| c.name.starts_with("turtlebot3_house::")));
}

#[test]
fn aws_small_house_has_85_meshes_and_2_spheres() {
    let file = data("aws_small_house/worlds/small_house.world");
    let w = load_world(&file, &ModelPath::for_file(&file, &[])).unwrap();
    assert_eq!(
        (w.count("mesh"), w.count("sphere")),
        (85, 2),
        "{:#?}",
        w.warnings
    );
    let b = w.bounds().unwrap().bounds();
    let want = [-9.5, 9.5, -5.7, 5.7, -0.04, 3.0];
    for (got, want) in b.iter().zip(want) {
        assert!((got - want).abs() < 0.1, "extent {b:?}");
    }
}

#[test]
fn bad_world_files_name_file_and_problem() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("w.sdf");
    std::fs::write(&f, "<sdf><world name='w'><model name='m'><link name='l'><collision name='c'><geometry><box><size>1 2</size></box></geometry></collision></link></model></world></sdf>").unwrap();
    let e = load_world(&f, &ModelPath::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("w.sdf") && e.contains("m::l::c") && e.contains("3 numbers"),
        "{e}"
    );
    std::fs::write(
        &f,
        "<sdf><world name='w'><model name='m'><pose>1 2 x 0 0 0</pose></model></world></sdf>",
    )
    .unwrap();
    let e = load_world(&f, &ModelPath::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("<pose> of m") && e.contains("'x'"), "{e}");
    std::fs::write(&f, "<sdf><world name='w'><model").unwrap();
    assert!(load_world(&f, &ModelPath::default())
        .unwrap_err()
        .to_string()
        .contains("not valid XML"));
    let e = load_world(&dir.path().join("none.sdf"), &ModelPath::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.sdf"), "{e}");
    // An unreadable mesh is a warning that names it.
    std::fs::write(&f, "<sdf><world name='w'><model name='m'><link name='l'><collision name='c'><geometry><mesh><uri>model://nope/x.dae</uri></mesh></geometry></collision></link></model></world></sdf>").unwrap();
    let w = load_world(&f, &ModelPath::default()).unwrap();
    assert!(
        w.collisions.is_empty() && w.warnings[0].contains("model://nope/x.dae"),
        "{:?}",
        w.warnings
    );
}

#[test]
fn poses_compose_through_model_link_and_collision() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("w.sdf");
    // model at x=10 turned 90deg; link 1 m ahead (-> +y); collision 0.5 m up.
    std::fs::write(
        &f,
        "<sdf version='1.7'><world name='w'><model name='m'><pose>10 0 0 0 0 1.5707963267948966</pose>\
         <model name='inner'><pose>0 0 1 0 0 0</pose><link name='l'><pose>1 0 0 0 0 0</pose>\
         <collision name='c'><pose>0 0 0.5 0 0 0</pose><geometry><box><size>2 0.2 1</size></box></geometry></collision>\
         <collision name='s'><geometry><sphere><radius>0.25</radius></sphere></geometry></collision></link></model></model></world></sdf>",
    )
    .unwrap();
    let w = load_world(&f, &ModelPath::default()).unwrap();
    assert_eq!(w.collisions.len(), 2);
    let b = w.collisions[0].aabb.bounds();
    let want = [9.9, 10.1, 0.0, 2.0, 1.0, 2.0];
    assert!(
        b.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-9),
        "{b:?}"
    );
    assert_eq!(w.collisions[0].name, "m::inner::l::c");
    let s = w.collisions[1].aabb.center();
    assert!((s.x - 10.0).abs() < 1e-9 && (s.y - 1.0).abs() < 1e-9 && (s.z - 1.0).abs() < 1e-9);
}
