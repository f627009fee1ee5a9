//! Bad values are refused by the command line itself, before any sandbox is built,
//! with exit 2 and a message naming the flag.

mod common;
use common::*;

fn refused(args: &[&str], flag: &str) {
    // A cache directory not made yet: a sandbox (and the LLM's reply cache) would make
    // it, so while it is missing nothing was built, no scenario planned.
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("stpr-cache");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args(args)
        .env("STPR_CACHE_DIR", &cache)
        .output()
        .expect("stpr runs");
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
    assert!(
        text(&o).contains(flag),
        "{args:?} names {flag}: {}",
        text(&o)
    );
    // Refused while parsing: no sandbox was built.
    assert!(
        !cache.exists(),
        "{args:?} built a sandbox before refusing: {}",
        text(&o)
    );
}

#[test]
fn plan_refuses_bad_numbers() {
    let s = scen("s2_hole.toml");
    refused(&["plan", &s, "--lattice=0"], "--lattice");
    refused(&["plan", &s, "--lattice=-0.05"], "--lattice");
    refused(&["plan", &s, "--lattice", "nan"], "--lattice");
    refused(&["plan", &s, "--lattice", "inf"], "--lattice");
    refused(&["plan", &s, "--k", "0"], "--k");
    refused(&["plan", &s, "--k=-5"], "--k");
    refused(&["plan", &s, "--rrt-iterations", "0"], "--rrt-iterations");
    refused(&["plan", &s, "--planner", "dijkstra"], "--planner");
    refused(&["plan", &s, "--temperature=-1"], "--temperature");
    refused(&["plan", &s, "--read-timeout-s", "0"], "--read-timeout-s");
    refused(&["plan", &s, "--sampling", "dense"], "--sampling");
    refused(&["plan", &s, "--min-cell", "0"], "--min-cell");
}

#[test]
fn eval_refuses_bad_numbers() {
    refused(&["eval", "--runs", "0"], "--runs");
    refused(&["eval", "--k", "1000,0"], "--k");
    refused(&["eval", "--planners", "astar,bfs"], "--planners");
}

#[test]
fn sandbox_limits_refuse_zero() {
    let p = example("fireplace.py");
    refused(&["audit", &p, "--fuel", "0"], "--fuel");
    refused(&["audit", &p, "--deadline-ms", "0"], "--deadline-ms");
    refused(&["fuzz", &p, "--memory-mb", "0"], "--memory-mb");
}

#[test]
fn help_lists_the_exit_codes() {
    for args in [vec!["--help"], vec!["plan", "--help"]] {
        let o = stpr(&args);
        assert_eq!(o.status.code(), Some(0));
        let t = text(&o);
        for word in [
            "uncertified",
            "no_path_within_budget",
            "infeasible",
            "undecided",
        ] {
            assert!(t.contains(word), "{args:?} --help mentions {word}");
        }
    }
}
