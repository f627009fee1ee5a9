//! `stpr-bench compiled`: the compiled tier against the interpreted tier, python3 and
//! native Rust on the fireplace and the S1 camera-cone predicates; lowering + compile
//! time per corpus predicate; optionally `stpr eval --runs 1` with each tier.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use stpr::points::uniform_in_box;
use stpr_runtime::compiled::Passes;
use stpr_runtime::{Sandbox, SandboxOptions, Tier, TierUsed};

use crate::{median, python_ns_per_point_of, stpr_exe};

/// A predicate written in Rust.
type Native = fn(f64, f64, f64) -> bool;

fn camera_native(x: f64, y: f64, z: f64) -> bool {
    let (cx, cy, cz) = (5.8, 3.8, 2.3);
    let (yaw, pitch) = (225f64.to_radians(), (-30f64).to_radians());
    let (half_h, half_v) = (90f64.to_radians() / 2.0, 60f64.to_radians() / 2.0);
    let (fx, fy, fz) = (
        pitch.cos() * yaw.cos(),
        pitch.cos() * yaw.sin(),
        pitch.sin(),
    );
    let (lx, ly, lz) = (-yaw.sin(), yaw.cos(), 0.0);
    let (ux, uy, uz) = (fy * lz - fz * ly, fz * lx - fx * lz, fx * ly - fy * lx);
    let (dx, dy, dz) = (x - cx, y - cy, z - cz);
    let depth = dx * fx + dy * fy + dz * fz;
    if !(0.3..=9.0).contains(&depth) {
        return false;
    }
    let side = dx * lx + dy * ly + dz * lz;
    let up = dx * ux + dy * uy + dz * uz;
    side.abs() <= depth * half_h.tan() && up.abs() <= depth * half_v.tan()
}

fn ns_per_point(rounds: usize, n: usize, mut f: impl FnMut()) -> f64 {
    let mut t = Vec::new();
    for _ in 0..rounds.max(1) {
        let s = Instant::now();
        f();
        t.push(s.elapsed().as_secs_f64() * 1e9 / n as f64);
    }
    median(t)
}

pub fn run(points: usize, rounds: usize, eval: bool) -> anyhow::Result<()> {
    // Warmed up: the sandbox's one-time work (the guest's memory image, built at its
    // first instance) is not any one predicate's lowering and compiling.
    let sandbox = Sandbox::with_options(SandboxOptions::default())?;
    sandbox.warm_up()?;
    println!("stpr bench compiled: ns per point, median of {rounds} rounds of {points} points (one evaluate call each: fresh instance, fuel, deadline and time budget on)\n");
    println!("| predicate | compiled, one-point pass | compiled, two-lane pass | interpreted | python3 | native | compiled (two-lane) vs python3 | lower + compile |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    let cases: [(&str, &str, Native); 2] = [
        (
            "examples/predicates/fireplace.py",
            "is_in_constraints_fireplace",
            crate::fireplace_native,
        ),
        (
            "tests/corpus/reply_s1_camera.py",
            "is_in_constraints_camera",
            camera_native,
        ),
    ];
    for (file, func, native) in cases {
        let path = stpr::repo_path(file);
        let src = std::fs::read_to_string(&path)?;
        let mut c = sandbox
            .load_with_tier(&src, None, Tier::Compiled)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut i = sandbox
            .load_with_tier(&src, None, Tier::Interpreted)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let b = c.info().bbox.unwrap_or(stpr::points::DEFAULT_BOX);
        let pts = uniform_in_box(&b, points, 7);
        let mut agree = true;
        // A load compiles the one-point pass; the two-lane pass comes after
        // PAIRING_POINTS points (these rounds stay below).
        let timed = |c: &mut stpr_runtime::Predicate| {
            ns_per_point(rounds, pts.len(), || {
                let e = c.evaluate(&pts);
                std::hint::black_box(&e);
            })
        };
        let one_point = timed(&mut c);
        let scalar_verdicts = c.evaluate(&pts).verdicts;
        anyhow::ensure!(
            c.compiled_passes() == Some(Passes::Scalar),
            "the two-lane pass came before {} points",
            stpr_runtime::PAIRING_POINTS
        );
        let mut asked = 0;
        while c.compiled_passes() == Some(Passes::Scalar)
            && asked < 2 * stpr_runtime::PAIRING_POINTS
        {
            c.evaluate(&pts);
            asked += pts.len() as u64;
        }
        let compiled = timed(&mut c);
        let paired = if c.compiled_passes() == Some(Passes::Paired) {
            format!("{compiled:.1} ns")
        } else {
            "n/a (not straight code)".into()
        };
        agree &= c.evaluate(&pts).verdicts == scalar_verdicts;
        let interpreted = ns_per_point(rounds.min(3), pts.len(), || {
            let e = i.evaluate(&pts);
            std::hint::black_box(&e);
        });
        agree &= c.evaluate(&pts).verdicts == i.evaluate(&pts).verdicts;
        let mut hits = 0usize;
        let native_ns = ns_per_point(rounds, pts.len(), || {
            hits = pts
                .iter()
                .filter(|p| native(std::hint::black_box(p[0]), p[1], p[2]))
                .count();
        });
        std::hint::black_box(hits);
        let python = python_ns_per_point_of(&path, func, &pts, rounds.min(3)).ok();
        println!(
            "| {} | {one_point:.1} ns | {paired} | {interpreted:.0} ns | {} | {native_ns:.1} ns | {} | {:.2} ms |{}",
            path.file_name().unwrap().to_string_lossy(),
            python.map_or("n/a".into(), |p| format!("{p:.0} ns")),
            match python {
                Some(p) if c.compiled_passes() == Some(Passes::Paired) => {
                    format!("{:.0}x faster", p / compiled)
                }
                Some(p) => format!("{:.0}x faster (one-point)", p / one_point),
                None => "n/a".into(),
            },
            c.compile_time().map_or(0.0, |t| t.as_secs_f64() * 1e3),
            if agree { "" } else { " (verdicts differ!)" }
        );
    }

    // Lowering (in the guest) + compiling, every corpus file, on a fresh sandbox so
    // nothing comes from its in-memory module cache.
    let fresh = Sandbox::with_options(SandboxOptions::default())?;
    fresh.warm_up()?;
    let dir = stpr::repo_path("tests/corpus");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "py"))
        .collect();
    files.sort();
    let (mut times, mut compiled, mut interpreted) = (Vec::new(), 0, 0);
    let mut checks = Vec::new();
    // The two-lane pass's compile (what a busy predicate pays once, later), on an
    // engine configured as the sandbox's fast one.
    let mut config = wasmtime::Config::new();
    config
        .consume_fuel(true)
        .epoch_interruption(true)
        .cranelift_opt_level(wasmtime::OptLevel::Speed);
    let engine = wasmtime::Engine::new(&config)?;
    let (mut paired_ms, mut pairable) = (Vec::new(), 0);
    // Files written to be refused (`# expect: refused`) test the fallback; the share
    // the issue asks about is of the predicates written as models write them.
    let (mut styled, mut styled_compiled) = (0, 0);
    let mut slowest = String::new();
    for f in &files {
        let src = std::fs::read_to_string(f)?;
        let refusal = src.starts_with("# expect: refused");
        styled += !refusal as usize;
        match fresh.load(&src, None) {
            Ok(p) if p.tier() == TierUsed::Compiled => {
                compiled += 1;
                styled_compiled += !refusal as usize;
                let ms = p.compile_time().unwrap_or_default().as_secs_f64() * 1e3;
                if times.iter().all(|&t| t < ms) {
                    slowest = f
                        .file_name()
                        .unwrap_or_default()
                        .to_string_lossy()
                        .into_owned();
                }
                times.push(ms);
                checks.push(p.translation_check_time().unwrap_or_default().as_secs_f64() * 1e3);
                if let Some(ir) = p.compiled_ir() {
                    let two =
                        stpr_runtime::compiled::compile(&engine, &engine, ir, Passes::Paired)?;
                    if two.paired {
                        pairable += 1;
                        paired_ms.push(two.compile_time.as_secs_f64() * 1e3);
                    }
                }
            }
            Ok(_) => interpreted += 1,
            Err(_) => {}
        }
    }
    let mut sorted = times.clone();
    sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!(
        "\ncorpus: {} files, {compiled} compiled, {interpreted} interpreted, {} load on neither tier; of the {styled} not written to be refused, {styled_compiled} compiled ({:.0}%); lower + compile per predicate: median {:.2} ms, max {:.2} ms ({slowest})",
        files.len(),
        files.len() - compiled - interpreted,
        100.0 * styled_compiled as f64 / styled.max(1) as f64,
        median(times),
        sorted.last().copied().unwrap_or(0.0)
    );
    if !checks.is_empty() {
        let most = checks.iter().copied().fold(0.0, f64::max);
        println!(
            "translation check at load (both tiers on {} probe points): median {:.2} ms, max {most:.2} ms",
            stpr_runtime::translation_probe_count(),
            median(checks),
        );
    }
    if !paired_ms.is_empty() {
        let most = paired_ms.iter().copied().fold(0.0, f64::max);
        println!(
            "{pairable} of them can have the two-lane pass; its compile (IR to machine code, once, after {} points): median {:.2} ms, max {most:.2} ms",
            stpr_runtime::PAIRING_POINTS,
            median(paired_ms),
        );
    }

    if eval {
        let exe = stpr_exe()?;
        println!("\n| stpr eval --runs 1 (S1-S4) | wall time |\n| --- | --- |");
        for tier in ["compiled", "interpreted"] {
            let out =
                std::env::temp_dir().join(format!("stpr-bench-eval-{tier}-{}", std::process::id()));
            let t = Instant::now();
            let status = Command::new(&exe)
                .args(["eval", "--runs", "1", "--tier", tier, "--out"])
                .arg(&out)
                .output()?;
            let secs = t.elapsed().as_secs_f64();
            let _ = std::fs::remove_dir_all(&out);
            anyhow::ensure!(
                status.status.success(),
                "stpr eval --tier {tier}: {}",
                String::from_utf8_lossy(&status.stderr)
            );
            println!("| --tier {tier} | {secs:.1} s |");
        }
    }
    Ok(())
}
