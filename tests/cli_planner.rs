//! End-to-end tests of `stpr world` and `stpr movingai`.

mod common;
use common::*;

#[test]
fn world_lists_every_collision_with_its_box() {
    let o = stpr(&[
        "world",
        &shared("worlds/turtlebot3_house/turtlebot3_gazebo/worlds/turtlebot3_house.world"),
        "--json",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["collisions"].as_array().unwrap().len(), 108);
    assert_eq!(
        j["counts"],
        serde_json::json!({"box": 100, "cylinder": 4, "sphere": 0, "mesh": 4})
    );
    let first = &j["collisions"][0];
    assert_eq!(first["aabb"].as_array().unwrap().len(), 6);
    let o = stpr(&[
        "world",
        &shared("worlds/aws_small_house/worlds/small_house.world"),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("87 collision elements (0 box, 0 cylinder, 2 sphere, 85 mesh)"),
        "{text}"
    );
    // Triangle counts per mesh (the walls' mesh has 241, per the data's README).
    let wall = text
        .lines()
        .find(|l| l.contains("HouseWallB_01_001"))
        .expect("the wall mesh is listed");
    assert_eq!(wall.split_whitespace().nth(1), Some("241"), "{wall}");
    let o = stpr(&[
        "world",
        &shared("worlds/aws_small_house/worlds/small_house.world"),
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let meshes = j["collisions"].as_array().unwrap();
    assert!(meshes
        .iter()
        .all(|c| c["geometry"] != "mesh" || c["triangles"].as_u64().unwrap() > 0));
    let o = stpr(&["world", "/no/such.world"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/no/such.world"));
}

#[test]
fn movingai_reports_every_problem_optimal() {
    let o = stpr(&[
        "movingai",
        &shared("movingai/maze-32-32-2.map"),
        &shared("movingai/maze-32-32-2-random-1.scen"),
    ]);
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.lines().count(), 334);
    assert_eq!(text.lines().last(), Some("333/333 optimal"));
    let o = stpr(&[
        "movingai",
        &shared("movingai/arena.map"),
        &shared("movingai/arena.map.scen"),
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (j["optimal"].as_u64(), j["total"].as_u64()),
        (Some(160), Some(160))
    );
}
