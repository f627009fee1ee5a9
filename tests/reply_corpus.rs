//! Replies as models write them (`tests/replies/*.md`, outcomes in
//! `tests/replies/manifest.json`): each goes through extraction and validation, and
//! through `stpr generate` against the scripted server on 127.0.0.1, where a refused
//! one must come back as one repair turn that lists every problem, most basic first.

mod scripted;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use scripted::{crate_scenario, serve, Answer, GOOD};
use serde::Deserialize;

#[derive(Deserialize, Debug)]
struct Entry {
    file: String,
    style: String,
    /// "accepted" or "refused".
    outcome: String,
    /// For refused replies: the problems' stages, in order.
    stages: Vec<String>,
    /// Text the problems (refused) must contain.
    contains: Vec<String>,
    /// Text the textual fixes' notes must contain.
    notes: Vec<String>,
}

fn corpus() -> Vec<(Entry, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/replies");
    let manifest: Vec<Entry> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    manifest
        .into_iter()
        .map(|e| {
            let text = std::fs::read_to_string(dir.join(&e.file)).unwrap();
            (e, text)
        })
        .collect()
}

fn cache_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache")
}

fn sandbox() -> stpr_runtime::Sandbox {
    std::env::set_var("STPR_CACHE_DIR", cache_dir());
    stpr_runtime::Sandbox::new().unwrap()
}

#[test]
fn the_corpus_is_large_and_varied() {
    let c = corpus();
    assert!(c.len() >= 25, "{} replies", c.len());
    let accepted = c.iter().filter(|(e, _)| e.outcome == "accepted").count();
    assert!(
        accepted >= 10 && c.len() - accepted >= 10,
        "{accepted} accepted of {}",
        c.len()
    );
    for (e, _) in &c {
        assert!(!e.style.is_empty() && (e.outcome == "accepted" || e.outcome == "refused"));
        assert_eq!(e.outcome == "refused", !e.stages.is_empty(), "{}", e.file);
    }
}

#[test]
fn every_reply_is_extracted_and_validated_as_its_manifest_says() {
    let sb = sandbox();
    let mut wrong = Vec::new();
    for (e, text) in corpus() {
        let got = stpr::generate::check_reply(&sb, &text, "crate");
        let notes = match &got {
            Ok(a) => a.notes.clone(),
            Err(r) => r.notes.clone(),
        };
        for n in &e.notes {
            if !notes.iter().any(|x| x.contains(n.as_str())) {
                wrong.push(format!("{}: no note with '{n}' in {notes:?}", e.file));
            }
        }
        if e.notes.is_empty() && !notes.is_empty() {
            wrong.push(format!("{}: unexpected notes {notes:?}", e.file));
        }
        match (e.outcome.as_str(), got) {
            ("accepted", Ok(a)) => {
                // Whatever was fixed, the predicate still forbids the crate and its box
                // contains it.
                let mut p = sb.load(&a.source, Some("crate")).unwrap();
                let v = p.evaluate(&[[1.0, 0.0, 0.25], [3.0, 0.0, 0.1]]).verdicts;
                if v != [
                    stpr_runtime::Verdict::Forbidden,
                    stpr_runtime::Verdict::Allowed,
                ] {
                    wrong.push(format!("{}: verdicts {v:?}", e.file));
                }
                if !(a.bbox[0] <= 0.5 && a.bbox[1] >= 1.5 && a.bbox[4] <= 0.0) {
                    wrong.push(format!("{}: box {:?}", e.file, a.bbox));
                }
            }
            ("refused", Err(r)) => {
                let stages: Vec<&str> = r.problems.iter().map(|p| p.stage.as_str()).collect();
                if stages != e.stages {
                    wrong.push(format!(
                        "{}: stages {stages:?}, expected {:?}: {:#?}",
                        e.file, e.stages, r.problems
                    ));
                }
                let text = stpr::generate::problems_text(&r.problems);
                for c in &e.contains {
                    if !text.contains(c.as_str()) {
                        wrong.push(format!("{}: '{c}' not in:\n{text}", e.file));
                    }
                }
            }
            (want, got) => wrong.push(format!(
                "{}: expected {want}, got {:?}",
                e.file,
                got.map(|a| a.bbox).map_err(|r| r.problems)
            )),
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n\n"));
}

fn generate(url: &str, dir: &Path, extra: &[&str]) -> (Output, serde_json::Value) {
    let s = crate_scenario(dir);
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args([
            "generate",
            s.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--llm", "openai", "--base-url", url])
        .args(extra)
        .env("STPR_CACHE_DIR", cache_dir())
        .output()
        .unwrap();
    let t = std::fs::read_to_string(out.join("transcript.json"))
        .map(|t| serde_json::from_str(&t).unwrap())
        .unwrap_or(serde_json::Value::Null);
    (o, t)
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn through_the_server_refused_replies_get_one_repair_turn_that_lists_everything() {
    for (e, reply) in corpus() {
        let s = serve(2, move |_, i| {
            Answer::now(if i == 0 {
                reply.clone()
            } else {
                GOOD.to_owned()
            })
        });
        let dir = tempfile::tempdir().unwrap();
        let (o, t) = generate(&s.url, dir.path(), &[]);
        assert_eq!(o.status.code(), Some(0), "{}: {}", e.file, text(&o));
        let py = std::fs::read_to_string(dir.path().join("out/crate.py")).unwrap();
        let reqs = s.requests.lock().unwrap();
        if e.outcome == "accepted" {
            assert_eq!(t["results"][0]["attempts"], 1, "{}", e.file);
            assert_eq!(reqs.len(), 1, "{}", e.file);
            let notes = t["exchanges"][0]["notes"].to_string();
            for n in &e.notes {
                assert!(notes.contains(n.as_str()), "{}: {notes}", e.file);
                println!("{}: {}", e.file, notes);
            }
            // The textual fixes are in the file that is written, and said there.
            if e.notes.iter().any(|n| n.contains("import math")) {
                assert!(
                    py.contains("\nimport math\ndef is_in_constraints_crate"),
                    "{py}"
                );
            }
            if e.notes.iter().any(|n| n.contains("order")) {
                assert!(
                    py.contains("# Added by stpr: get_bounding_box_crate()"),
                    "{py}"
                );
                assert!(
                    text(&o).contains("note    crate (attempt 1)"),
                    "{}",
                    text(&o)
                );
            }
        } else {
            assert_eq!(t["results"][0]["attempts"], 2, "{}", e.file);
            let msgs = reqs[1]["messages"].as_array().unwrap();
            assert_eq!(msgs.len(), 4, "{}", e.file);
            assert_eq!(msgs[2]["content"].as_str().unwrap(), corpus_reply(&e.file));
            let repair = msgs[3]["content"].as_str().unwrap();
            for c in &e.contains {
                assert!(
                    repair.contains(c.as_str()),
                    "{}: '{c}' not in the repair turn:\n{repair}",
                    e.file
                );
            }
            // Numbered, most basic first, as many as there were problems.
            let mut at = 0;
            for (i, stage) in e.stages.iter().enumerate() {
                let item = format!("{}. [{stage}]", i + 1);
                let pos = repair[at..]
                    .find(&item)
                    .unwrap_or_else(|| panic!("{}: no '{item}' in order in:\n{repair}", e.file));
                at += pos;
            }
            assert!(
                !repair.contains(&format!("{}. [", e.stages.len() + 1)),
                "{repair}"
            );
            assert_eq!(
                t["exchanges"][0]["validation"]["stage"],
                e.stages[0].as_str()
            );
        }
    }
}

fn corpus_reply(file: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/replies")
            .join(file),
    )
    .unwrap()
}

#[test]
fn a_failed_generation_names_the_first_and_the_last_failure() {
    let first = corpus_reply("syntax_error_and_no_box.md");
    let last = corpus_reply("box_as_dict.md");
    let s = serve(2, move |_, i| {
        Answer::now(if i == 0 { first.clone() } else { last.clone() })
    });
    let dir = tempfile::tempdir().unwrap();
    let (o, t) = generate(&s.url, dir.path(), &["--max-repairs", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = t["results"][0]["error"].as_str().unwrap();
    assert!(err.starts_with("no valid predicate for 'crate' after 2 attempt(s); attempt 2 failed at box: get_bounding_box_crate()"), "{err}");
    assert!(
        err.contains("; attempt 1 failed at parse: line 3: SyntaxError"),
        "{err}"
    );
    assert!(err.contains("(and 1 more problem(s))"), "{err}");
    // The printed line says the same.
    assert!(
        text(&o).contains("failed  no valid predicate for 'crate' after 2 attempt(s)"),
        "{}",
        text(&o)
    );
}

fn replay(dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args([
            "generate",
            dir.join("s.toml").to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ])
        .env("STPR_CACHE_DIR", cache_dir())
        .output()
        .unwrap()
}

#[test]
fn a_replay_miss_says_which_turn_and_why() {
    let dir = tempfile::tempdir().unwrap();
    let s = crate_scenario(dir.path());
    let bad = dir.path().join("bad.md");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/replies/forbids_below_floor.md"),
        &bad,
    )
    .unwrap();
    let add = Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args([
            "replies",
            "add",
            s.to_str().unwrap(),
            "--object",
            "crate",
            "--reply",
            bad.to_str().unwrap(),
        ])
        .env("STPR_CACHE_DIR", cache_dir())
        .output()
        .unwrap();
    assert_eq!(add.status.code(), Some(0), "{}", text(&add));
    // The stored first reply fails validation; no repair was stored.
    let o = replay(dir.path());
    assert_eq!(o.status.code(), Some(1));
    let t = text(&o);
    assert!(
        t.contains("for repair turn 1: the stored reply to attempt 1 failed validation"),
        "{t}"
    );
    assert!(
        t.contains("attempt 1 failed validation: answers: is_in_constraints_crate("),
        "{t}"
    );
    assert!(
        t.contains("is True, but that point is outside the box"),
        "{t}"
    );
    assert!(!t.contains("the prompt changed"), "{t}");
    // Storing the repair with --previous completes the conversation.
    let good = dir.path().join("good.md");
    std::fs::write(&good, GOOD).unwrap();
    let add = Command::new(env!("CARGO_BIN_EXE_stpr"))
        .args([
            "replies",
            "add",
            s.to_str().unwrap(),
            "--object",
            "crate",
            "--reply",
            good.to_str().unwrap(),
            "--previous",
            bad.to_str().unwrap(),
        ])
        .env("STPR_CACHE_DIR", cache_dir())
        .output()
        .unwrap();
    assert_eq!(add.status.code(), Some(0), "{}", text(&add));
    let o = replay(dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // A changed scenario misses on the first turn, and says so.
    let toml = std::fs::read_to_string(&s)
        .unwrap()
        .replace("Do not touch the crate.", "Keep off the crate.");
    std::fs::write(&s, toml).unwrap();
    let t = text(&replay(dir.path()));
    assert!(
        t.contains("for the first turn: the prompt changed since it was recorded"),
        "{t}"
    );
}
