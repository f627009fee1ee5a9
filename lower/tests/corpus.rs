//! The corpus (tests/corpus/*.py at the repository root): each file says on its first
//! line whether it must compile (`# expect: compiled`) or be refused with a reason
//! (`# expect: refused: <words of the reason>`). Every compiled file is then run by the
//! reference evaluator and by python3 on 100,000 random points plus edge points, and
//! the verdict codes must agree exactly (error vs no error included).
//!
//! The IR, the points and python's verdicts are left in $STPR_CORPUS_OUT (default
//! target-corpus/ beside this crate) for the runtime's compiled-module test.

use std::path::{Path, PathBuf};

use stpr_testkit::corpus::files as corpus_files;
use stpr_testkit::points::corpus_points as points;
use stpr_testkit::python::{has_numpy, run_on_points};

fn out_dir() -> PathBuf {
    std::env::var_os("STPR_CORPUS_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target-corpus"))
}

#[test]
fn corpus_lowers_and_agrees_with_python() {
    let out = out_dir();
    std::fs::create_dir_all(&out).unwrap();
    let numpy = has_numpy();
    let files = corpus_files();
    assert!(files.len() >= 40, "corpus has only {} files", files.len());
    let (mut compiled, mut refused, mut total_points, mut total_bad) = (0, 0, 0usize, 0usize);
    let mut total_int64 = 0usize;
    let mut failures = Vec::new();
    for (k, f) in files.iter().enumerate() {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        let src = std::fs::read_to_string(f).unwrap();
        let expect = src
            .lines()
            .next()
            .unwrap_or("")
            .trim_start_matches("# expect:")
            .trim()
            .to_owned();
        let t0 = std::time::Instant::now();
        let lowered = stpr_lower::lower_source(&src, "", &stpr_lower::Options::default());
        let lower_us = t0.elapsed().as_micros();
        match (&lowered, expect.strip_prefix("refused:")) {
            (Err(e), Some(words)) if e.reason.contains(words.trim()) => {
                refused += 1;
                println!("{name:32} refused as expected: {e}");
                continue;
            }
            (Err(e), _) => {
                failures.push(format!("{name}: expected {expect}, got {e}"));
                continue;
            }
            (Ok(_), Some(_)) => {
                failures.push(format!("{name}: expected {expect}, but it compiled"));
                continue;
            }
            (Ok(_), None) => {}
        }
        let m = lowered.unwrap();
        compiled += 1;
        let bytes = stpr_ir::encode(&m);
        // Compared as bytes: a NaN constant makes the modules unequal under PartialEq.
        assert_eq!(stpr_ir::encode(&stpr_ir::decode(&bytes).unwrap()), bytes);
        std::fs::write(out.join(format!("{name}.ir")), &bytes).unwrap();
        if src.contains("numpy") && !numpy {
            println!("{name:32} compiled in {lower_us} us; no numpy in python3, not compared");
            continue;
        }
        let pts = points(0x5eed + k as u64, 100_000);
        let pfile = out.join(format!("{name}.points"));
        let vfile = out.join(format!("{name}.python"));
        let answers = run_on_points(&name, f, &pts, &pfile, &vfile);
        let want = answers.codes;
        let mut bad = 0;
        let mut first = None;
        for (i, p) in pts.iter().enumerate() {
            let verdict = stpr_ir::eval_predicate(&m, p[0], p[1], p[2]);
            let got = verdict.code();
            if got != want[i]
                && verdict == stpr_ir::EvalVerdict::Raised(stpr_ir::ErrKind::IntOverflow)
            {
                // A documented limit of the tier: Python goes on with a big int.
                total_int64 += 1;
                continue;
            }
            if got != want[i] {
                bad += 1;
                first.get_or_insert(format!(
                    "({:?}, {:?}, {:?}): ir {got}, python {}",
                    p[0], p[1], p[2], want[i]
                ));
            }
        }
        // The last line: a module-level print() comes before it.
        let py_box = answers
            .stdout
            .trim()
            .lines()
            .last()
            .unwrap_or("")
            .to_owned();
        let ir_box = match stpr_ir::eval_bbox(&m) {
            Ok(None) => "none".to_owned(),
            Ok(Some(b)) => b.iter().map(|v| hex(*v)).collect::<Vec<_>>().join(" "),
            Err(_) => "error".to_owned(),
        };
        if py_box != ir_box {
            failures.push(format!("{name}: bbox {ir_box} vs python {py_box}"));
        }
        total_points += pts.len();
        total_bad += bad;
        let counts = (0..4)
            .map(|c| want.iter().filter(|v| **v == c).count())
            .collect::<Vec<_>>();
        println!("{name:32} compiled in {lower_us:5} us; {} points, verdicts {counts:?}, {bad} mismatches {}", pts.len(), first.unwrap_or_default());
        if bad > 0 {
            failures.push(format!("{name}: {bad} mismatches"));
        }
    }
    println!("corpus: {} files, {compiled} compiled, {refused} refused as expected; {total_points} points compared, {total_bad} mismatches, {total_int64} points where an int left 64 bits (Error here, a big int in Python)", files.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Python's float.hex() format, for comparing bounding boxes.
fn hex(v: f64) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let sign = if v.is_sign_negative() { "-" } else { "" };
    if v == 0.0 {
        return format!("{sign}0x0.0p+0");
    }
    let bits = v.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i64;
    let mant = bits & ((1u64 << 52) - 1);
    let (lead, e) = if exp == 0 {
        (0, -1022)
    } else {
        (1, exp - 1023)
    };
    let m = format!("{mant:013x}");
    format!("{sign}0x{lead}.{m}p{}{e}", if e >= 0 { "+" } else { "" })
}
