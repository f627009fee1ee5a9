//! `stpr audit`'s work: run a predicate on points and keep what it did and cost.

use serde::Serialize;
use stpr_runtime::{Audit, Sandbox, Verdict};

use crate::points::{uniform_in_box, DEFAULT_BOX};

/// Where the audited points come from.
#[derive(Clone, Debug)]
pub enum Points {
    /// These points (read from a file named `from`).
    Given {
        /// The points.
        points: Vec<[f64; 3]>,
        /// Where they came from, for the report.
        from: String,
    },
    /// `n` random points in this box.
    InBox {
        /// The box.
        bbox: [f64; 6],
        /// How many.
        n: usize,
        /// The sampler's seed.
        seed: u64,
    },
    /// `n` random points in the predicate's own box, or the default box without one.
    OwnBox {
        /// How many.
        n: usize,
        /// The sampler's seed.
        seed: u64,
    },
}

/// The result of an audit, as `stpr audit --json` prints it (the verdicts apart).
#[derive(Clone, Debug, Serialize)]
pub struct AuditReport {
    /// The predicate file.
    pub predicate_file: String,
    /// The sandbox's audit.
    #[serde(flatten)]
    pub audit: Audit,
    /// Where the points came from.
    pub points_from: String,
    /// The box they were drawn from, if they were drawn.
    pub sample_box: Option<[f64; 6]>,
    /// Why the predicate's bounding-box function was refused, if it was.
    pub bbox_error: Option<String>,
    /// One verdict per point, in input order.
    #[serde(skip)]
    pub verdicts: Vec<Verdict>,
    /// False when the predicate did not load (the audit says why).
    #[serde(skip)]
    pub loaded: bool,
}

/// Loads `source` and evaluates it on `points`.
pub fn audit_source(
    sandbox: &Sandbox,
    file: &str,
    source: &str,
    object: Option<&str>,
    points: Points,
) -> AuditReport {
    let mut predicate = match sandbox.load(source, object) {
        Ok(p) => p,
        Err(rejected) => {
            return AuditReport {
                predicate_file: file.to_owned(),
                audit: *rejected.audit,
                points_from: "none (not loaded)".into(),
                sample_box: None,
                bbox_error: None,
                verdicts: vec![],
                loaded: false,
            }
        }
    };
    let info = predicate.info().clone();
    let (pts, from, sample_box) = match points {
        Points::Given { points, from } => (points, from, None),
        Points::InBox { bbox, n, seed } => {
            (uniform_in_box(&bbox, n, seed), "--bbox".into(), Some(bbox))
        }
        Points::OwnBox { n, seed } => match info.bbox {
            Some(b) => (
                uniform_in_box(&b, n, seed),
                info.bbox_function.clone().unwrap_or_default(),
                Some(b),
            ),
            None => (
                uniform_in_box(&DEFAULT_BOX, n, seed),
                "the default box".into(),
                Some(DEFAULT_BOX),
            ),
        },
    };
    let evaluation = predicate.evaluate(&pts);
    AuditReport {
        predicate_file: file.to_owned(),
        audit: predicate.audit(),
        points_from: from,
        sample_box,
        bbox_error: info.bbox_error,
        verdicts: evaluation.verdicts,
        loaded: true,
    }
}
