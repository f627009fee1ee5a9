//! `stpr node` on the wire: the node and a ROS 2 peer (Eclipse Cyclone DDS's Python
//! binding and rosbags, `tests/ros/peer.py`) in a private network namespace made for the
//! test (`unshare -n`, lo up with multicast and the 224.0.0.0/4 route), so no DDS
//! traffic leaves loopback. The peer joins after the node has published and checks the
//! mask, the filter info and the status, and runs the predicates in CPython to check
//! that every cell near a forbidden point is keepout.
//!
//! Skipped, saying so, only where `unshare -n` is not permitted.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{scen, stpr, text};

/// Generous hang guard for the node to publish and for the peer (seconds).
const TIMEOUT_S: u32 = 300;

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Can this process make a network namespace?
fn unshare_permitted() -> Result<(), String> {
    match Command::new("unshare").args(["-n", "true"]).output() {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(format!(
            "`unshare -n true` failed: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) => Err(format!("cannot run unshare: {e}")),
    }
}

/// The world's bounds, as `stpr world --json` reports them.
fn world_bounds(world: &str) -> [f64; 6] {
    let o = stpr(&["world", &repo(world).display().to_string(), "--json"]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let b: Vec<f64> = v["bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    b.try_into().unwrap()
}

/// The scenario's predicates, validated by `stpr generate` (replayed replies).
fn predicates(scenario: &str, dir: &Path) -> PathBuf {
    let out = dir.join("predicates");
    let o = stpr(&[
        "generate",
        &scen(scenario),
        "--out",
        &out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    out
}

struct Expect {
    width: usize,
    height: usize,
    resolution: f64,
    origin: [f64; 2],
    radius: f64,
    heights: Vec<f64>,
}

/// Runs the node with `node_flags` and the late peer in a fresh network namespace;
/// returns the peer's JSON report (None when the test is skipped).
fn late_join(scenario: &str, node_flags: &[&str], e: &Expect) -> Option<serde_json::Value> {
    if let Err(why) = unshare_permitted() {
        eprintln!("skipping: this test needs a private network namespace and {why}");
        return None;
    }
    let dir = tempfile::tempdir().unwrap();
    let preds = predicates(scenario, dir.path());
    let mut node: Vec<String> = vec![
        env!("CARGO_BIN_EXE_stpr").into(),
        "node".into(),
        scen(scenario),
    ];
    node.extend(node_flags.iter().map(|s| s.to_string()));
    let f = |x: f64| format!("{x:?}");
    let mut peer: Vec<String> = vec![
        "python3".into(),
        repo("tests/ros/peer.py").display().to_string(),
        "--width".into(),
        e.width.to_string(),
        "--height".into(),
        e.height.to_string(),
        "--resolution".into(),
        f(e.resolution),
        "--origin".into(),
        f(e.origin[0]),
        f(e.origin[1]),
        "--predicates".into(),
        preds.display().to_string(),
        "--radius".into(),
        f(e.radius),
        "--timeout".into(),
        TIMEOUT_S.to_string(),
        "--heights".into(),
    ];
    peer.extend(e.heights.iter().map(|&z| f(z)));
    let script = format!(
        "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec python3 {} \"$0\" \"$1\" {TIMEOUT_S}",
        repo("tests/ros/late_join.py").display()
    );
    let o = Command::new("unshare")
        .args(["-n", "sh", "-c", &script])
        .arg(serde_json::to_string(&node).unwrap())
        .arg(serde_json::to_string(&peer).unwrap())
        .env(
            "STPR_CACHE_DIR",
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache"),
        )
        .output()
        .expect("unshare runs");
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let last = out.lines().last().unwrap_or("");
    let report: serde_json::Value = serde_json::from_str(last).unwrap_or_else(|_| {
        panic!(
            "no JSON report from the peer (exit {:?}):\n{}",
            o.status.code(),
            text(&o)
        )
    });
    assert!(
        o.status.success(),
        "the peer's checks failed (exit {:?}): {}\nstderr:\n{}",
        o.status.code(),
        serde_json::to_string_pretty(&report).unwrap(),
        String::from_utf8_lossy(&o.stderr)
    );
    eprintln!("the peer saw: {report}");
    Some(report)
}

/// The resolution as the message carries it (float32).
fn f32_res(r: f64) -> f64 {
    f64::from(r as f32)
}

#[test]
fn a_late_peer_gets_the_proved_mask_of_the_whole_world_at_5_cm() {
    let b = world_bounds("scenarios/worlds/house.sdf");
    let res = f32_res(0.05);
    let cells = |lo: f64, hi: f64| ((hi - lo) / res - 1e-9).ceil() as usize;
    let e = Expect {
        width: cells(b[0], b[1]),
        height: cells(b[2], b[3]),
        resolution: res,
        origin: [b[0], b[2]],
        radius: 0.22,
        heights: vec![0.01, 0.05, 0.1, 0.141],
    };
    // The default grid covers the bounds, and not by a whole cell more.
    assert!(e.width as f64 * res >= b[1] - b[0] && ((e.width - 1) as f64) * res < b[1] - b[0]);
    let Some(r) = late_join("s2_hole.toml", &[], &e) else {
        return;
    };
    assert_eq!(r["received"]["mask"], true);
    assert_eq!(r["frame"], "map");
    assert_eq!(r["filter_info"]["type"], 0);
    assert_eq!(
        r["filter_info"]["filter_mask_topic"],
        "/keepout_filter_mask"
    );
    let status = &r["status"];
    assert_eq!(status["cells"], (e.width * e.height) as u64);
    assert!(r["forbidden_points"].as_u64().unwrap() > 100, "{r}");
    assert_eq!(r["violations"], 0, "{r}");
    // The hole (radius 0.5 m) keeps out a disk of 0.72 m round it: about 650 cells of
    // 5 cm, plus the walls; most of the house is free.
    let (free, keepout) = (r["free"].as_u64().unwrap(), r["keepout"].as_u64().unwrap());
    assert!(keepout > 600 && free > keepout, "{r}");
}

#[test]
fn resolution_origin_and_size_are_the_flags() {
    let e = Expect {
        width: 60,
        height: 50,
        resolution: f32_res(0.1),
        origin: [-6.0, -4.0],
        radius: 0.22,
        heights: vec![0.01, 0.07, 0.141],
    };
    let flags = [
        "--resolution",
        "0.1",
        "--origin",
        "-6,-4",
        "--cells",
        "60,50",
    ];
    let Some(r) = late_join("s4_fireplace.toml", &flags, &e) else {
        return;
    };
    assert_eq!(r["violations"], 0, "{r}");
    assert!(r["forbidden_points"].as_u64().unwrap() > 0, "{r}");
}

/// Runs `stpr ARGS` in a network namespace of its own with no interface up: should it
/// get as far as DDS (it must not), nothing leaves the namespace.
fn stpr_offline(args: &[&str]) -> std::process::Output {
    Command::new("unshare")
        .arg("-n")
        .arg(env!("CARGO_BIN_EXE_stpr"))
        .args(args)
        .env(
            "STPR_CACHE_DIR",
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache"),
        )
        .output()
        .expect("unshare runs")
}

#[test]
fn bad_input_is_refused_before_joining_the_domain() {
    if let Err(why) = unshare_permitted() {
        eprintln!("skipping: this test needs a private network namespace and {why}");
        return;
    }
    let scenario = scen("s2_hole.toml");
    for (flags, says) in [
        (vec!["--resolution", "0"], "above 0"),
        (vec!["--origin", "1"], "two numbers"),
        (vec!["--cells", "0,5"], "at least one cell"),
        (vec!["--mask-topic", "keepout"], "absolute"),
        (vec!["--status-topic", "/a b"], "bad status topic"),
        (vec!["--frame", ""], "frame"),
        (vec!["--resolution", "0.00001"], "below"),
    ] {
        let mut args = vec!["node", scenario.as_str()];
        args.extend(flags.iter());
        let o = stpr_offline(&args);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {}", text(&o));
        assert!(text(&o).contains(says), "{flags:?}: {}", text(&o));
    }
    let o = stpr_offline(&["node", "no/such/scenario.toml"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}
