//! `stpr generate --llm openai` against a real HTTP server on 127.0.0.1 that this test
//! starts and scripts: every case ends in a validated predicate or a clear error, and
//! the transcript records it.

mod scripted;

use std::net::TcpListener;
use std::path::Path;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use scripted::{
    crate_scenario as scenario, reply_json, serve_script as serve, Answer, Server, GOOD,
};

struct Run {
    out: Output,
    transcript: serde_json::Value,
    dir: tempfile::TempDir,
}

fn generate(server: &Server, extra: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path());
    let out_dir = dir.path().join("out");
    let out = Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args([
            "generate",
            s.to_str().unwrap(),
            "--llm",
            "openai",
            "--base-url",
            &server.url,
            "--out",
            out_dir.to_str().unwrap(),
        ])
        .args(extra)
        .env(
            "STPR_CACHE_DIR",
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache"),
        )
        .env("STPR_TEST_KEY", "sk-secret-do-not-print")
        .args(["--api-key-env", "STPR_TEST_KEY"])
        .output()
        .unwrap();
    let transcript = std::fs::read_to_string(out_dir.join("transcript.json"))
        .map(|t| serde_json::from_str(&t).unwrap())
        .unwrap_or(serde_json::Value::Null);
    Run {
        out,
        transcript,
        dir,
    }
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn assert_validated(r: &Run, attempts: u64) {
    assert_eq!(r.out.status.code(), Some(0), "{}", text(&r.out));
    let py = std::fs::read_to_string(r.dir.path().join("out/crate.py")).unwrap();
    assert!(py.contains("def is_in_constraints_crate"));
    assert_eq!(r.transcript["results"][0]["ok"], true);
    assert_eq!(r.transcript["results"][0]["attempts"], attempts);
    assert!(!text(&r.out).contains("sk-secret"), "the API key leaked");
    assert!(!serde_json::to_string(&r.transcript)
        .unwrap()
        .contains("sk-secret"));
}

fn assert_failed(r: &Run, needle: &str) {
    assert_eq!(r.out.status.code(), Some(1), "{}", text(&r.out));
    assert_eq!(r.transcript["results"][0]["ok"], false);
    let err = r.transcript["results"][0]["error"].as_str().unwrap();
    assert!(err.contains(needle), "expected '{needle}' in: {err}");
    assert!(text(&r.out).contains(needle), "{}", text(&r.out));
}

#[test]
fn a_good_fenced_reply_is_validated_and_recorded() {
    let s = serve(vec![Answer::now(format!(
        "Here you go:\n```python\n{GOOD}```\n"
    ))]);
    let r = generate(&s, &["--temperature", "0.3", "--llm-seed", "42"]);
    assert_validated(&r, 1);
    let req = &s.requests.lock().unwrap()[0];
    assert_eq!(req["temperature"], 0.3);
    assert_eq!(req["top_p"], 0.7);
    assert_eq!(req["seed"], 42);
    assert_eq!(req["messages"][0]["role"], "system");
    assert!(req["messages"][1]["content"]
        .as_str()
        .unwrap()
        .contains("Do not touch the crate."));
    let ex = &r.transcript["exchanges"][0];
    assert_eq!(ex["usage"]["prompt_tokens"], 100);
    // The model the server says answered (the scripted server echoes the request's).
    assert_eq!(ex["model"], stpr::defaults::LLM_MODEL);
    assert_eq!(ex["validation"]["result"], "ok");
    assert!(ex["latency_seconds"].as_f64().unwrap() > 0.0);
}

#[test]
fn record_stores_live_replies_for_replay() {
    let s = serve(vec![Answer::now(GOOD.to_owned())]);
    let r = generate(&s, &["--record"]);
    assert_validated(&r, 1);
    let book: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(r.dir.path().join("s.replies.json")).unwrap(),
    )
    .unwrap();
    let stored: Vec<&serde_json::Value> = book["replies"].as_object().unwrap().values().collect();
    assert_eq!(stored.len(), 1);
    assert_eq!(stored[0]["object"], "crate");
    assert_eq!(stored[0]["content"], GOOD);
    // Replaying it needs no server at all.
    let out = r.dir.path().join("again");
    let o = Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args([
            "generate",
            r.dir.path().join("s.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .env(
            "STPR_CACHE_DIR",
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache"),
        )
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(out.join("crate.py").exists());
}

#[test]
fn unfenced_code_and_two_blocks_are_accepted() {
    let s = serve(vec![Answer::now(GOOD.to_owned())]);
    assert_validated(&generate(&s, &[]), 1);
    let (pred, bbox) = GOOD.split_at(GOOD.find("def get_bounding_box").unwrap());
    let s = serve(vec![Answer::now(format!(
        "```python\n{pred}```\nAnd the box:\n```py\n{bbox}```"
    ))]);
    assert_validated(&generate(&s, &[]), 1);
}

#[test]
fn a_wrong_name_and_a_syntax_error_are_repaired() {
    let wrong = GOOD.replace("is_in_constraints_crate", "is_in_constraints_box");
    let broken = GOOD.replace(
        "def is_in_constraints_crate(x, y, z):",
        "def is_in_constraints_crate(x, y, z)",
    );
    let s = serve(vec![
        Answer::now(wrong),
        Answer::now(broken),
        Answer::now(GOOD.to_owned()),
    ]);
    let r = generate(&s, &[]);
    assert_validated(&r, 3);
    let ex = r.transcript["exchanges"].as_array().unwrap();
    assert!(ex[0]["validation"]["error"]
        .as_str()
        .unwrap()
        .contains("it defines: is_in_constraints_box"));
    assert!(ex[1]["validation"]["error"]
        .as_str()
        .unwrap()
        .contains("SyntaxError"));
    // The repair turn carries the error back to the model.
    let reqs = s.requests.lock().unwrap();
    let msgs = reqs[2]["messages"].as_array().unwrap();
    assert_eq!(msgs.len(), 6);
    assert_eq!(msgs[2]["role"], "assistant");
    assert!(msgs[5]["content"].as_str().unwrap().contains("SyntaxError"));
}

#[test]
fn repairs_stop_at_the_limit() {
    let wrong = GOOD.replace("is_in_constraints_crate", "is_in_constraints_box");
    let s = serve(vec![Answer::now(wrong.clone()), Answer::now(wrong)]);
    let r = generate(&s, &["--max-repairs", "1"]);
    assert_failed(&r, "attempt 2");
    assert_eq!(r.transcript["exchanges"].as_array().unwrap().len(), 2);
}

#[test]
fn a_429_is_retried_honouring_retry_after() {
    let s = serve(vec![
        Answer::StatusWith(
            429,
            "{\"error\":\"slow down\"}".into(),
            vec![("Retry-After", "0")],
        ),
        Answer::now(GOOD.to_owned()),
    ]);
    assert_validated(&generate(&s, &[]), 1);
    assert_eq!(s.requests.lock().unwrap().len(), 2);
}

#[test]
fn a_500_until_retries_run_out_is_a_clear_error() {
    let e500 = || {
        Answer::StatusWith(
            500,
            "{\"error\":\"boom\"}".into(),
            vec![("Retry-After", "0")],
        )
    };
    let s = serve(vec![e500(), e500(), e500()]);
    let r = generate(&s, &["--retries", "2"]);
    assert_failed(&r, "kept answering 500 after 3 attempts");
    assert_eq!(
        r.transcript["exchanges"][0]["validation"]["stage"],
        "request"
    );
}

#[test]
fn a_server_that_never_answers_times_out() {
    let s = serve(vec![Answer::Hang]);
    let started = std::time::Instant::now();
    let r = generate(&s, &["--read-timeout-s", "1"]);
    assert!(started.elapsed() < Duration::from_secs(15));
    assert_failed(&r, "no answer from");
}

#[test]
fn invalid_json_unauthorized_cut_off_and_no_choices_are_named() {
    let s = serve(vec![Answer::Raw("this is not json".into())]);
    assert_failed(&generate(&s, &[]), "not chat-completions JSON");
    let s = serve(vec![Answer::Status(401, "{\"error\":\"bad key\"}".into())]);
    assert_failed(&generate(&s, &[]), "check the API key in $STPR_TEST_KEY");
    let s = serve(vec![Answer::Raw("{\"choices\": []}".into())]);
    assert_failed(&generate(&s, &[]), "no choices");
    let cut = reply_json("test-model", "def is_in_constraints_crate(x, y", "length");
    let s = serve(vec![Answer::Raw(cut)]);
    assert_failed(
        &generate(&s, &["--max-tokens", "16"]),
        "cut off by the token limit (max_tokens = 16)",
    );
}

#[test]
fn a_dead_endpoint_is_a_clear_error() {
    // Bind then drop: nothing listens on that port any more.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let s = Server {
        url: format!("http://127.0.0.1:{port}/v1"),
        requests: Arc::new(Mutex::new(Vec::new())),
    };
    assert_failed(&generate(&s, &[]), "cannot connect to");
}
