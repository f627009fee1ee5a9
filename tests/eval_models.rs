//! `stpr eval --llm openai` against the scripted server on 127.0.0.1: every run is its
//! own request (its own seed, never from the reply cache), and `--models` gives the
//! paper's model comparison from per-model latencies and failure rates.

mod scripted;

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use scripted::{crate_scenario, serve, Answer, GOOD};

fn eval(url: &str, dir: &Path, extra: &[&str]) -> Output {
    let s = crate_scenario(dir);
    Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args([
            "eval",
            s.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ])
        .args([
            "--llm",
            "openai",
            "--base-url",
            url,
            "--planners",
            "astar",
            "--k",
            "300",
        ])
        .args(extra)
        .env(
            "STPR_CACHE_DIR",
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache"),
        )
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn repeated_runs_are_real_requests_even_with_the_cache_on() {
    let s = serve(6, |_, _| Answer::now(GOOD));
    let dir = tempfile::tempdir().unwrap();
    for _ in 0..2 {
        let o = eval(
            &s.url,
            dir.path(),
            &["--runs", "3", "--llm-seed", "10", "--cache"],
        );
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        assert!(
            text(&o).contains("runs.json (every request)"),
            "{}",
            text(&o)
        );
    }
    let reqs = s.requests.lock().unwrap();
    // Two evaluations of three runs: six requests, none answered from a cache.
    assert_eq!(reqs.len(), 6);
    let seeds: Vec<u64> = reqs.iter().map(|r| r["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, [10, 11, 12, 10, 11, 12]);
    let runs = json(&dir.path().join("out/runs.json"));
    let runs = runs.as_array().unwrap();
    assert_eq!(runs.len(), 3);
    for (i, r) in runs.iter().enumerate() {
        assert_eq!(r["run"], i as u64);
        assert_eq!(r["llm_seed"], 10 + i as u64);
        assert_eq!(r["generated"], true);
        assert_eq!(r["prompt_tokens"], 100);
        assert_eq!(r["transcript"]["exchanges"][0]["reply_source"], "openai");
        assert!(r["llm_latency_seconds"].as_f64().unwrap() > 0.0);
    }
    // The planner ran on every run's own predicates: STPR-A* 3/3 around the crate.
    let t1 = json(&dir.path().join("out/eval.json"));
    let stpr = t1["table1"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["method"] == "STPR-A*")
        .unwrap()
        .clone();
    assert_eq!(
        (stpr["runs"].as_u64(), stpr["successes"].as_u64()),
        (Some(3), Some(3)),
        "{stpr}"
    );
}

#[test]
fn the_model_comparison_reflects_each_models_latency_and_failures() {
    let broken = "```python\ndef is_in_constraints_crate(x, y, z)\n    return True\n```";
    // fast: at once; slow: after 200 ms; flaky: a broken reply on odd seeds (half the
    // runs), repairs included, so those runs fail with --max-repairs 1.
    let s = serve(14, move |req, _| {
        let seed = req["seed"].as_u64().unwrap_or(0);
        match req["model"].as_str().unwrap_or("") {
            "fast" => Answer::now(GOOD),
            "slow" => Answer::Reply {
                content: GOOD.into(),
                delay: Duration::from_millis(200),
            },
            "flaky" if seed % 2 == 1 => Answer::now(broken),
            "flaky" => Answer::now(GOOD),
            _ => Answer::Status(404, "{\"error\":\"no such model\"}".into()),
        }
    });
    let dir = tempfile::tempdir().unwrap();
    let o = eval(
        &s.url,
        dir.path(),
        &[
            "--runs",
            "4",
            "--models",
            "fast,slow,flaky",
            "--max-repairs",
            "1",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // 4 + 4 + (4 + 2 repairs) requests.
    assert_eq!(s.requests.lock().unwrap().len(), 14);
    let m = json(&dir.path().join("out/models.json"));
    let rows = m["models"].as_array().unwrap();
    let row = |name: &str| rows.iter().find(|r| r["model"] == name).unwrap().clone();
    let (fast, slow, flaky) = (row("fast"), row("slow"), row("flaky"));
    assert_eq!(
        (fast["runs"].as_u64(), fast["successes"].as_u64()),
        (Some(4), Some(4))
    );
    assert_eq!(slow["successes"], 4);
    assert_eq!(
        (flaky["generated"].as_u64(), flaky["successes"].as_u64()),
        (Some(2), Some(2))
    );
    assert_eq!(flaky["repair_rounds_mean"], 0.5);
    assert_eq!(fast["tokens_mean"], 150.0);
    assert_eq!(flaky["tokens_mean"], 225.0);
    // Each model's prompting time is its runs' (mean and sample deviation), and the
    // slow model's runs each waited for its 200 ms replies: a floor that no load on the
    // machine can lower (nothing here bounds a time from above).
    let runs = json(&dir.path().join("out/runs.json"));
    let runs = runs.as_array().unwrap();
    let seconds = |model: &str, field: &str| -> Vec<f64> {
        runs.iter()
            .filter(|r| r["model"] == model)
            .map(|r| r[field].as_f64().unwrap())
            .collect()
    };
    for row in [&fast, &slow, &flaky] {
        let name = row["model"].as_str().unwrap();
        let t = seconds(name, "prompting_seconds");
        assert_eq!(t.len(), 4, "{name}");
        let mean = t.iter().sum::<f64>() / 4.0;
        let sd = (t.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        assert!(
            close(row["prompting_mean"].as_f64().unwrap(), mean),
            "{name}: {row} {t:?}"
        );
        assert!(
            close(row["prompting_sd"].as_f64().unwrap(), sd),
            "{name}: {row} {t:?}"
        );
    }
    let slow_latency = seconds("slow", "llm_latency_seconds");
    assert!(slow_latency.iter().all(|&l| l >= 0.2), "{slow_latency:?}");
    assert!(slow["prompting_mean"].as_f64().unwrap() >= 0.2, "{slow}");
    // The tables, as markdown and CSV.
    let md = std::fs::read_to_string(dir.path().join("out/models.md")).unwrap();
    assert!(md.contains("| flaky | crate test | 2/4 | 2/4 |"), "{md}");
    assert!(md.contains("### Prompting time per model"), "{md}");
    assert!(
        text(&o).contains("| fast | crate test | 4/4 | 4/4 |"),
        "{}",
        text(&o)
    );
    let csv = std::fs::read_to_string(dir.path().join("out/models.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(
        csv.lines()
            .any(|l| l.starts_with("\"slow\",\"crate test\",4,4,4,")),
        "{csv}"
    );
    // Every run's request is recorded with its outcome; failed ones say why.
    let failed: Vec<&serde_json::Value> = runs
        .iter()
        .filter(|r| r["outcome"] == "generation_failed")
        .collect();
    assert_eq!(failed.len(), 2);
    assert!(failed
        .iter()
        .all(|r| r["model"] == "flaky" && r["llm_seed"].as_u64().unwrap() % 2 == 1));
    assert!(
        failed[0]["error"].as_str().unwrap().contains("SyntaxError"),
        "{}",
        failed[0]["error"]
    );
    assert!(runs
        .iter()
        .filter(|r| r["model"] == "fast")
        .all(|r| r["outcome"] == "found"));
}

#[test]
fn a_model_comparison_needs_a_live_llm() {
    let dir = tempfile::tempdir().unwrap();
    let s = crate_scenario(dir.path());
    let o = Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args([
            "eval",
            s.to_str().unwrap(),
            "--models",
            "a,b",
            "--out",
            dir.path().join("o").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("a model comparison asks a live LLM: add --llm openai"),
        "{}",
        text(&o)
    );
}
