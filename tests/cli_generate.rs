//! `stpr prompt` and `stpr generate` with the offline replay backend.

mod common;
use common::*;

#[test]
fn prompt_renders_the_four_parts() {
    let o = stpr(&["prompt", &scen("s4_fireplace.toml")]);
    assert_eq!(o.status.code(), Some(0));
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(t.contains(
        "You are a robot placed in a house and need to get to a room with an active fireplace"
    ));
    assert!(
        t.contains("- room 'kitchen': x 0.00..6.00, y -4.00..0.00"),
        "environment block: {t}"
    );
    assert!(
        t.contains("x=0.5\ny=1.1\nz=0\nH_0 = 1000 (heat intensity)"),
        "constraint block: {t}"
    );
    assert!(
        t.contains("def is_in_constraints_<OBJ>(x, y, z):")
            && t.contains("Rename <OBJ> to fireplace")
    );
    // Facts reach the prompt (S3's animal).
    let t =
        String::from_utf8_lossy(&stpr(&["prompt", &scen("s3_raccoon.toml")]).stdout).into_owned();
    assert!(t.contains("A raccoon (an animal) is in the kitchen"));
}

#[test]
fn user_templates_are_used_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    copy_prompts(dir.path());
    std::fs::write(dir.path().join("system.txt"), "ROBOT ROLE: {{role}}\n").unwrap();
    let o = stpr(&[
        "prompt",
        &scen("s2_hole.toml"),
        "--prompts",
        dir.path().to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("ROBOT ROLE: You are a robot"));
    std::fs::write(dir.path().join("system.txt"), "{{persona}}\n").unwrap();
    let o = stpr(&[
        "prompt",
        &scen("s2_hole.toml"),
        "--prompts",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("system.txt") && e.contains("{{persona}}"), "{e}");
}

#[test]
fn replay_generates_every_scenario_offline_with_repairs_recorded() {
    for s in ["s1_camera", "s2_hole", "s3_raccoon", "s4_fireplace"] {
        let dir = tempfile::tempdir().unwrap();
        let o = stpr(&[
            "generate",
            &scen(&format!("{s}.toml")),
            "--out",
            dir.path().to_str().unwrap(),
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{s}: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        let t: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("transcript.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(t["backend"], "replay");
        assert_eq!(t["results"][0]["ok"], true);
        if s == "s2_hole" || s == "s1_camera" {
            // The stored first replies are wrong (a wrong name; a box too small) and repaired.
            assert_eq!(t["results"][0]["attempts"], 2, "{s}");
            assert_eq!(t["exchanges"][0]["validation"]["result"], "failed");
        }
        assert!(std::fs::read_dir(dir.path()).unwrap().any(|e| e
            .unwrap()
            .path()
            .extension()
            .is_some_and(|x| x == "py")));
    }
}

#[test]
fn a_changed_prompt_misses_the_replay_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    copy_prompts(dir.path());
    std::fs::write(dir.path().join("system.txt"), "{{role}} Be brief.\n").unwrap();
    let out = dir.path().join("out");
    let o = stpr(&[
        "generate",
        &scen("s4_fireplace.toml"),
        "--prompts",
        dir.path().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("no stored reply"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}
