//! End-to-end tests of `stpr audit` and `stpr fuzz`: the binary as a user runs it.

mod common;
use common::*;

use std::process::Output;

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {}", text(o)))
}

#[test]
fn audit_json_has_every_field_and_counts_add_up() {
    let o = stpr(&[
        "audit",
        &example("fireplace.py"),
        "--points",
        "500",
        "--seed",
        "3",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let j = json(&o);
    for field in [
        "function",
        "source_sha256",
        "points",
        "forbidden",
        "allowed",
        "errors",
        "fuel",
        "peak_memory_bytes",
        "wall_seconds",
        "outcome",
        "message",
    ] {
        assert!(j.get(field).is_some(), "missing {field}: {j}");
    }
    for f in ["total", "p50", "p99", "max"] {
        assert!(j["fuel"][f].as_u64().unwrap() > 0, "fuel.{f}");
    }
    assert_eq!(j["function"], "is_in_constraints_fireplace");
    assert_eq!(j["outcome"], "ok");
    assert_eq!(j["points"], 500);
    let sum = j["forbidden"].as_u64().unwrap()
        + j["allowed"].as_u64().unwrap()
        + j["errors"].as_u64().unwrap();
    assert_eq!(sum, 500);
    assert!(j["forbidden"].as_u64().unwrap() > 0 && j["allowed"].as_u64().unwrap() > 0);
    assert_eq!(j["source_sha256"].as_str().unwrap().len(), 64);
    // Same seed, same answers.
    let again = json(&stpr(&[
        "audit",
        &example("fireplace.py"),
        "--points",
        "500",
        "--seed",
        "3",
        "--json",
    ]));
    assert_eq!(again["forbidden"], j["forbidden"]);
}

#[test]
fn verdicts_follow_the_points_file_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let pts = dir.path().join("pts.csv");
    // Origin of the fireplace (forbidden), far away (allowed), NaN (allowed: no
    // comparison with NaN is true), 1e308 (OverflowError in the predicate: an error).
    std::fs::write(&pts, "x,y,z\n0.5,1.1,0\n50,50,0\nnan,0,0\n1e308,0,0\n").unwrap();
    let out = dir.path().join("v.txt");
    let o = stpr(&[
        "audit",
        &example("fireplace.py"),
        "--points-file",
        pts.to_str().unwrap(),
        "--verdicts-out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "per-point errors still exit 0: {}",
        text(&o)
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "1\n0\n0\nE\n");
    assert!(text(&o).contains("OverflowError"), "{}", text(&o));
}

#[test]
fn a_limit_exits_1_and_the_log_appends() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("spin.py");
    std::fs::write(
        &src,
        "def is_in_constraints_spin(x, y, z):\n    while True:\n        pass\n",
    )
    .unwrap();
    let log = dir.path().join("audit.jsonl");
    for _ in 0..2 {
        let o = stpr(&[
            "audit",
            src.to_str().unwrap(),
            "--points",
            "3",
            "--fuel",
            "1000000",
            "--audit-log",
            log.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        let j = json(&o);
        assert_eq!(j["outcome"], "out_of_fuel");
        assert_eq!(j["errors"], 3);
        assert!(j["message"]
            .as_str()
            .unwrap()
            .contains("fuel budget of 1000000"));
    }
    let lines = std::fs::read_to_string(&log).unwrap();
    assert_eq!(lines.lines().count(), 2);
    assert!(lines
        .lines()
        .all(|l| l.contains("\"outcome\":\"out_of_fuel\"")));

    // A rejected predicate: exit 1 and a message that says why.
    std::fs::write(&src, "import os\n").unwrap();
    let o = stpr(&["audit", src.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o).contains("load_error") && text(&o).contains("allowed modules: math"),
        "{}",
        text(&o)
    );
}

#[test]
fn usage_errors_exit_2_and_name_the_problem() {
    let o = stpr(&["audit", "/no/such/predicate.py"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("/no/such/predicate.py"), "{}", text(&o));
    let o = stpr(&["audit", &example("fireplace.py"), "--bbox", "0,1,2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("--bbox") && text(&o).contains("got 3"),
        "{}",
        text(&o)
    );
    let o = stpr(&["audit", &example("fireplace.py"), "--points", "many"]);
    assert_eq!(o.status.code(), Some(2));
    let dir = tempfile::tempdir().unwrap();
    let pts = dir.path().join("bad.csv");
    std::fs::write(&pts, "1,2,3\n4,five,6\n").unwrap();
    let o = stpr(&[
        "audit",
        &example("fireplace.py"),
        "--points-file",
        pts.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("bad.csv:2"), "{}", text(&o));
}

#[test]
fn an_explicit_box_overrides_the_predicates_own() {
    let o = stpr(&[
        "audit",
        &example("fireplace.py"),
        "--bbox",
        "40,41,40,41,0,0",
        "--json",
    ]);
    let j = json(&o);
    assert_eq!(j["forbidden"], 0, "nothing is hot 55 m away: {j}");
    assert_eq!(
        j["sample_box"],
        serde_json::json!([40.0, 41.0, 40.0, 41.0, 0.0, 0.0])
    );
}

#[test]
fn fuzz_reports_reproducible_findings() {
    let o = stpr(&["fuzz", &example("flaky.py"), "--cases", "600", "--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let j = json(&o);
    let kinds: Vec<&str> = j["findings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["kind"].as_str().unwrap())
        .collect();
    for k in [
        "exception",
        "non_bool",
        "outside_bounding_box",
        "fuel_outlier",
    ] {
        assert!(kinds.contains(&k), "{k} not in {kinds:?}");
    }
    // Every finding's input reproduces it through `audit --points-file`.
    let dir = tempfile::tempdir().unwrap();
    for f in j["findings"].as_array().unwrap() {
        let kind = f["kind"].as_str().unwrap();
        let input = f["input"].as_str().unwrap();
        let pts = dir.path().join(format!("{kind}.csv"));
        std::fs::write(&pts, format!("{input}\n")).unwrap();
        let out = dir.path().join(format!("{kind}.v"));
        stpr(&[
            "audit",
            &example("flaky.py"),
            "--points-file",
            pts.to_str().unwrap(),
            "--verdicts-out",
            out.to_str().unwrap(),
        ]);
        let v = std::fs::read_to_string(&out).unwrap();
        match kind {
            "exception" | "non_bool" => assert_eq!(v, "E\n", "{kind} {input}"),
            "outside_bounding_box" => assert_eq!(v, "1\n", "{kind} {input}"),
            _ => {}
        }
    }

    let o = stpr(&["fuzz", &example("bad_bbox.py"), "--cases", "400"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("outside_bounding_box"), "{}", text(&o));

    let o = stpr(&["fuzz", &example("camera.py"), "--cases", "400"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "a sound predicate has no findings: {}",
        text(&o)
    );
}

#[test]
fn fuzz_catches_nondeterminism_and_load_errors() {
    let dir = tempfile::tempdir().unwrap();
    // State kept between calls: the answer depends on how many points came before.
    let src = dir.path().join("moody.py");
    std::fs::write(
        &src,
        "calls = [0]\ndef is_in_constraints_moody(x, y, z):\n    calls[0] += 1\n    return calls[0] % 7 == 0\n",
    )
    .unwrap();
    let o = stpr(&["fuzz", src.to_str().unwrap(), "--cases", "200", "--json"]);
    let j = json(&o);
    assert!(
        j["findings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["kind"] == "nondeterminism"),
        "{j}"
    );
    std::fs::write(&src, "def is_in_constraints_x(x, y, z)\n    return True\n").unwrap();
    let o = stpr(&["fuzz", src.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let j = json(&o);
    assert_eq!(j["findings"][0]["kind"], "load_error");
    assert!(j["findings"][0]["message"]
        .as_str()
        .unwrap()
        .contains("SyntaxError"));
}

#[test]
fn fuzz_finds_a_predicate_that_lies_after_many_calls() {
    // Honest for its first 500 calls, then it allows everything: the reversed fresh
    // run lies on the same late calls, so only asking points alone shows it.
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("liar.py");
    std::fs::write(
        &src,
        "calls = [0]\n\
         def is_in_constraints_liar(x, y, z):\n    calls[0] += 1\n    if calls[0] > 500:\n        return False\n    return x < 0.5\n\
         def get_bounding_box_liar():\n    return (0.0, 1.0, 0.0, 1.0, 0.0, 1.0)\n",
    )
    .unwrap();
    let o = stpr(&["fuzz", src.to_str().unwrap(), "--cases", "2000", "--json"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let j = json(&o);
    let f = j["findings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["kind"] == "nondeterminism" && f["message"].as_str().unwrap().contains("alone"))
        .unwrap_or_else(|| panic!("no call-count finding: {j}"));
    assert!(f["message"]
        .as_str()
        .unwrap()
        .contains("depends on earlier calls"));
    // Its input reproduces the honest answer when audited alone.
    let row = f["input"].as_str().unwrap();
    let x: f64 = row.split(',').next().unwrap().parse().unwrap();
    assert!(
        x < 0.5,
        "the lie is an allowed point that should be forbidden: {row}"
    );
}

#[test]
fn boxes_whose_span_overflows_never_crash_audit_or_fuzz() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("huge.py");
    std::fs::write(
        &src,
        "def is_in_constraints_huge(x, y, z):\n    return x > 0\n\
         def get_bounding_box_huge():\n    return (-1e308, 1e308, -1.0, 1.0, 0.0, 1.0)\n",
    )
    .unwrap();
    for cmd in ["audit", "fuzz"] {
        let o = stpr(&[cmd, src.to_str().unwrap(), "--json"]);
        assert!(
            matches!(o.status.code(), Some(0) | Some(1)),
            "{cmd} ends with a verdict, not a panic: {}",
            text(&o)
        );
        let j = json(&o);
        assert!(j.is_object(), "{cmd} printed its report");
    }
    // A box given on the command line is checked before anything runs.
    let o = stpr(&[
        "audit",
        src.to_str().unwrap(),
        "--bbox",
        "-1e308,1e308,0,1,0,1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("overflows"), "{}", text(&o));
}
