//! `stpr audit`: run a predicate on points and report what it did and what it cost.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use serde::Serialize;
use stpr_runtime::{Audit, Outcome};

use crate::points::{parse_box, read_csv, uniform_in_box, DEFAULT_BOX};
use crate::{read_source, LimitArgs, UsageError};

#[derive(Args, Clone, Debug)]
pub struct AuditArgs {
    /// The predicate's Python source.
    pub predicate: PathBuf,
    /// Number of random points (ignored with --points-file).
    #[arg(long, default_value_t = 1000)]
    pub points: usize,
    /// Seed of the point sampler.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Sample here instead of in the predicate's own bounding box:
    /// xmin,xmax,ymin,ymax,zmin,zmax. Without either, -10,10,-10,10,0,2.
    #[arg(long, value_name = "BOX", allow_hyphen_values = true)]
    pub bbox: Option<String>,
    /// Evaluate the x,y,z rows of this CSV file (a header line is allowed).
    #[arg(long, value_name = "CSV")]
    pub points_file: Option<PathBuf>,
    /// Write one line per input point: 1 forbidden, 0 allowed, E error.
    #[arg(long, value_name = "FILE")]
    pub verdicts_out: Option<PathBuf>,
    /// Pick is_in_constraints_<OBJECT> when the file defines several.
    #[arg(long)]
    pub object: Option<String>,
    /// Append the audit as one JSON line to this file.
    #[arg(long, value_name = "FILE")]
    pub audit_log: Option<PathBuf>,
    #[command(flatten)]
    pub limits: LimitArgs,
    /// Print the audit as one JSON object.
    #[arg(long)]
    pub json: bool,
}

impl AuditArgs {
    pub fn for_demo(predicate: PathBuf, verdicts_out: PathBuf, audit_log: PathBuf) -> AuditArgs {
        AuditArgs {
            predicate,
            points: 2000,
            seed: 0,
            bbox: None,
            points_file: None,
            verdicts_out: Some(verdicts_out),
            object: None,
            audit_log: Some(audit_log),
            limits: LimitArgs {
                fuel: None,
                memory_mb: None,
                deadline_ms: None,
            },
            json: false,
        }
    }
}

/// The JSON shape of `stpr audit --json`: the audit plus where the points came from.
#[derive(Serialize)]
struct Report<'a> {
    predicate_file: String,
    #[serde(flatten)]
    audit: &'a Audit,
    points_from: String,
    sample_box: Option<[f64; 6]>,
    bbox_error: Option<String>,
}

pub fn run(args: &AuditArgs) -> anyhow::Result<ExitCode> {
    let source = read_source(&args.predicate)?;
    let given_box = match &args.bbox {
        Some(b) => Some(parse_box(b).map_err(|e| UsageError(format!("--bbox: {e}")))?),
        None => None,
    };
    let file_points = match &args.points_file {
        Some(f) => Some(read_csv(f)?),
        None => None,
    };
    let sandbox = args.limits.sandbox()?;
    let mut predicate = match sandbox.load(&source, args.object.as_deref()) {
        Ok(p) => p,
        Err(rejected) => {
            report(
                args,
                &rejected.audit,
                "none (not loaded)".into(),
                None,
                None,
            )?;
            return Ok(ExitCode::from(1));
        }
    };
    let info = predicate.info().clone();
    let (points, from, sample_box) = match (file_points, given_box, info.bbox) {
        (Some(p), _, _) => {
            let n = p.len();
            (
                p,
                format!(
                    "{} rows of {}",
                    n,
                    args.points_file.as_ref().unwrap().display()
                ),
                None,
            )
        }
        (None, Some(b), _) => (
            uniform_in_box(&b, args.points, args.seed),
            "--bbox".into(),
            Some(b),
        ),
        (None, None, Some(b)) => (
            uniform_in_box(&b, args.points, args.seed),
            info.bbox_function.clone().unwrap_or_default(),
            Some(b),
        ),
        (None, None, None) => (
            uniform_in_box(&DEFAULT_BOX, args.points, args.seed),
            "the default box".into(),
            Some(DEFAULT_BOX),
        ),
    };
    let evaluation = predicate.evaluate(&points);
    let audit = predicate.audit();
    if let Some(path) = &args.verdicts_out {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(path)
                .map_err(|e| UsageError(format!("cannot write {}: {e}", path.display())))?,
        );
        for v in &evaluation.verdicts {
            writeln!(f, "{}", v.symbol())?;
        }
        f.flush()?;
    }
    report(args, &audit, from, sample_box, info.bbox_error.clone())?;
    Ok(if audit.outcome == Outcome::Ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn report(
    args: &AuditArgs,
    audit: &Audit,
    points_from: String,
    sample_box: Option<[f64; 6]>,
    bbox_error: Option<String>,
) -> anyhow::Result<()> {
    if let Some(log) = &args.audit_log {
        stpr_runtime::append_jsonl(log, audit).map_err(|e| {
            UsageError(format!("cannot append to audit log {}: {e}", log.display()))
        })?;
    }
    if args.json {
        let r = Report {
            predicate_file: args.predicate.display().to_string(),
            audit,
            points_from,
            sample_box,
            bbox_error,
        };
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    print!(
        "{}",
        table(args, audit, &points_from, sample_box, bbox_error.as_deref())
    );
    Ok(())
}

fn table(
    args: &AuditArgs,
    a: &Audit,
    points_from: &str,
    sample_box: Option<[f64; 6]>,
    bbox_error: Option<&str>,
) -> String {
    let mut s = String::new();
    let mut row = |k: &str, v: String| s.push_str(&format!("{k:<12}{v}\n"));
    row("file", args.predicate.display().to_string());
    row(
        "function",
        if a.function.is_empty() {
            "(none)".into()
        } else {
            a.function.clone()
        },
    );
    row("sha256", a.source_sha256.clone());
    let b = sample_box
        .map(|b| {
            format!(
                " in [{}, {}] x [{}, {}] x [{}, {}]",
                b[0], b[1], b[2], b[3], b[4], b[5]
            )
        })
        .unwrap_or_default();
    row("points", format!("{}{b} (from {points_from})", a.points));
    if let Some(e) = bbox_error {
        row("bbox error", e.lines().last().unwrap_or(e).to_string());
    }
    row(
        "verdicts",
        format!(
            "forbidden {}  allowed {}  error {}",
            a.forbidden, a.allowed, a.errors
        ),
    );
    row(
        "fuel/point",
        format!(
            "p50 {}  p99 {}  max {}  (total {}, load {})",
            a.fuel.p50, a.fuel.p99, a.fuel.max, a.fuel.total, a.load_fuel
        ),
    );
    row(
        "memory",
        format!(
            "peak {:.1} MiB",
            a.peak_memory_bytes as f64 / (1 << 20) as f64
        ),
    );
    row(
        "wall",
        format!(
            "{:.1} ms ({} instance{})",
            a.wall_seconds * 1e3,
            a.instances,
            if a.instances == 1 { "" } else { "s" }
        ),
    );
    row("outcome", a.outcome.to_string());
    if let Some(m) = &a.message {
        let label = if a.outcome == Outcome::Ok {
            "first error"
        } else {
            "message"
        };
        row(label, indent(m));
    }
    if a.output_dropped_bytes > 0 {
        row(
            "output",
            format!("{} bytes past the cap were dropped", a.output_dropped_bytes),
        );
    }
    s
}

fn indent(m: &str) -> String {
    m.lines().collect::<Vec<_>>().join("\n            ")
}
