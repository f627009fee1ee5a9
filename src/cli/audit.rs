//! `stpr audit`: run a predicate on points and print what it did and what it cost.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use stpr::audit::{audit_source, AuditReport, Points};
use stpr::points::{parse_box, read_csv};
use stpr::{defaults, read_source, InputError};
use stpr_runtime::{Audit, Outcome};

use super::args::LimitArgs;
use super::term::clean;

#[derive(Args, Clone, Debug)]
pub struct AuditArgs {
    /// The predicate's Python source.
    pub predicate: PathBuf,
    /// Number of random points (ignored with --points-file).
    #[arg(long, default_value_t = defaults::AUDIT_POINTS)]
    pub points: usize,
    /// Seed of the point sampler.
    #[arg(long, default_value_t = defaults::SEED)]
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

pub fn run(args: &AuditArgs) -> anyhow::Result<ExitCode> {
    let source = read_source(&args.predicate)?;
    let points = match (&args.points_file, &args.bbox) {
        (Some(f), _) => {
            let points = read_csv(f)?;
            Points::Given {
                from: format!("{} rows of {}", points.len(), f.display()),
                points,
            }
        }
        (None, Some(b)) => Points::InBox {
            bbox: parse_box(b).map_err(|e| InputError(format!("--bbox: {e}")))?,
            n: args.points,
            seed: args.seed,
        },
        (None, None) => Points::OwnBox {
            n: args.points,
            seed: args.seed,
        },
    };
    let sandbox = args.limits.sandbox()?;
    let file = args.predicate.display().to_string();
    let report = audit_source(&sandbox, &file, &source, args.object.as_deref(), points);
    if let Some(path) = &args.verdicts_out {
        if report.loaded {
            write_verdicts(path, &report)?;
        }
    }
    if let Some(log) = &args.audit_log {
        stpr_runtime::append_jsonl(log, &report.audit).map_err(|e| {
            InputError(format!("cannot append to audit log {}: {e}", log.display()))
        })?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", table(&report));
    }
    Ok(if report.loaded && report.audit.outcome == Outcome::Ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn write_verdicts(path: &std::path::Path, report: &AuditReport) -> anyhow::Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path)
            .map_err(|e| InputError(format!("cannot write {}: {e}", path.display())))?,
    );
    for v in &report.verdicts {
        writeln!(f, "{}", v.symbol())?;
    }
    f.flush()?;
    Ok(())
}

/// The human-readable audit; every text the guest produced goes through [`clean`].
fn table(r: &AuditReport) -> String {
    let a: &Audit = &r.audit;
    let mut s = String::new();
    let mut row = |k: &str, v: String| s.push_str(&format!("{k:<12}{v}\n"));
    row("file", r.predicate_file.clone());
    row(
        "function",
        if a.function.is_empty() {
            "(none)".into()
        } else {
            clean(&a.function).into_owned()
        },
    );
    row("sha256", a.source_sha256.clone());
    let b = r
        .sample_box
        .map(|b| {
            format!(
                " in [{}, {}] x [{}, {}] x [{}, {}]",
                b[0], b[1], b[2], b[3], b[4], b[5]
            )
        })
        .unwrap_or_default();
    row(
        "points",
        format!("{}{b} (from {})", a.points, clean(&r.points_from)),
    );
    if let Some(e) = &r.bbox_error {
        row(
            "bbox error",
            clean(e.lines().last().unwrap_or(e)).into_owned(),
        );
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
    row(
        "tier",
        match &a.tier_reason {
            Some(why) => format!("{} ({})", a.tier, clean(why)),
            None => a.tier.to_string(),
        },
    );
    row("outcome", a.outcome.to_string());
    if let Some(m) = &a.message {
        let label = if a.outcome == Outcome::Ok {
            "first error"
        } else {
            "message"
        };
        row(label, indent(&clean(m)));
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
