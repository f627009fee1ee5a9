//! The audit record of one predicate, and the append-only JSON-lines log.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// How a predicate's run ended. `Ok` means no limit was hit; per-point exceptions and
/// non-bool returns are counted as errors but leave the outcome `Ok`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// No limit was hit.
    Ok,
    /// The source did not load (syntax error, raising module body, no predicate...).
    LoadError,
    /// A point's, the batch's or the load's fuel ran out.
    OutOfFuel,
    /// The memory cap refused a growth, or a MemoryError was raised.
    MemoryLimit,
    /// A call's deadline or the predicate's time budget passed.
    Deadline,
    /// The wasm stack overflowed or Python's recursion limit was hit.
    StackOverflow,
    /// Any other trap, or the guest broke its protocol with the host.
    Trap,
}

impl Outcome {
    /// The snake_case name used in the JSON log.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Ok => "ok",
            Outcome::LoadError => "load_error",
            Outcome::OutOfFuel => "out_of_fuel",
            Outcome::MemoryLimit => "memory_limit",
            Outcome::Deadline => "deadline",
            Outcome::StackOverflow => "stack_overflow",
            Outcome::Trap => "trap",
        }
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Fuel spent per point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FuelStats {
    /// Sum over the points.
    pub total: u64,
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Largest.
    pub max: u64,
}

impl FuelStats {
    /// Nearest-rank percentiles over the points that ran.
    pub fn from_samples(samples: &[u64]) -> FuelStats {
        let mut t = FuelTally::default();
        samples.iter().for_each(|&f| t.add(f, 1));
        t.stats()
    }
}

/// Fuel per point, run-length encoded: a compiled batch charges every point of a
/// chunk the same share, so it adds one run instead of one sample per point.
#[derive(Clone, Debug, Default)]
pub struct FuelTally(Vec<(u64, u64)>);

impl FuelTally {
    /// `count` more points that used `fuel` each.
    pub fn add(&mut self, fuel: u64, count: u64) {
        match self.0.last_mut() {
            Some((f, n)) if *f == fuel => *n += count,
            _ if count > 0 => self.0.push((fuel, count)),
            _ => {}
        }
    }

    /// A mark to [`FuelTally::rewind`] to.
    pub fn mark(&self) -> (usize, u64) {
        (self.0.len(), self.0.last().map_or(0, |r| r.1))
    }

    /// Forgets what was added since `mark`.
    pub fn rewind(&mut self, mark: (usize, u64)) {
        self.0.truncate(mark.0);
        if let Some(last) = self.0.last_mut() {
            last.1 = mark.1;
        }
    }

    /// Nearest-rank percentiles over the points that ran.
    pub fn stats(&self) -> FuelStats {
        let mut runs = self.0.clone();
        runs.sort_unstable();
        let n: u64 = runs.iter().map(|r| r.1).sum();
        if n == 0 {
            return FuelStats::default();
        }
        let rank = |p: f64| {
            let want = ((p * n as f64).ceil() as u64).clamp(1, n);
            let mut seen = 0;
            for &(f, c) in &runs {
                seen += c;
                if seen >= want {
                    return f;
                }
            }
            runs[runs.len() - 1].0
        };
        FuelStats {
            total: runs
                .iter()
                .fold(0u64, |a, r| a.saturating_add(r.0.saturating_mul(r.1))),
            p50: rank(0.50),
            p99: rank(0.99),
            max: runs[runs.len() - 1].0,
        }
    }
}

/// Everything an auditor wants to know about one predicate's run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Audit {
    /// `is_in_constraints_<obj>`, or empty when the predicate never loaded.
    pub function: String,
    /// Hex sha256 of the predicate's source text.
    pub source_sha256: String,
    /// Points asked about, over all `evaluate` calls.
    pub points: u64,
    /// Points answered `True`.
    pub forbidden: u64,
    /// Points answered `False` with no limit hit.
    pub allowed: u64,
    /// Points without a trustworthy answer (errors, limits, not run).
    pub errors: u64,
    /// Fuel spent evaluating points (loading is counted in `load_fuel`).
    pub fuel: FuelStats,
    /// Fuel spent loading: the first load, each call's fresh reload, reloads after traps.
    pub load_fuel: u64,
    /// Largest linear memory any of the predicate's instances grew to, in bytes.
    pub peak_memory_bytes: u64,
    /// Wall time spent in the sandbox (loads and batches), in seconds.
    pub wall_seconds: f64,
    /// The predicate's total wall-clock budget (`Limits::predicate_time`), in seconds.
    #[serde(default)]
    pub time_budget_seconds: f64,
    /// How many fresh instances were made (1, plus one per later call, plus one per trap).
    pub instances: u32,
    /// The first limit hit, or `Ok`.
    pub outcome: Outcome,
    /// The reason for a non-ok outcome, or the first per-point error.
    pub message: Option<String>,
    /// Bytes the predicate printed that were dropped past the output cap.
    pub output_dropped_bytes: u64,
    /// The tier the points ran on.
    #[serde(default)]
    pub tier: crate::TierUsed,
    /// Why the predicate is not on the compiled tier (None when it is, or when the
    /// interpreted tier was asked for).
    #[serde(default)]
    pub tier_reason: Option<String>,
    /// Boxes asked about (interval evaluation, compiled predicates only).
    #[serde(default)]
    pub box_queries: u64,
    /// Fuel spent on box queries (loading the interval evaluator included).
    #[serde(default)]
    pub box_fuel: u64,
}

/// Appends one JSON object per line; never rewrites what is there.
pub fn append_jsonl(path: &Path, audit: &Audit) -> std::io::Result<()> {
    let mut line = serde_json::to_string(audit).map_err(std::io::Error::other)?;
    line.push('\n');
    let mut f = OpenOptions::new().create(true).append(true).open(path)?;
    f.write_all(line.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_use_nearest_rank() {
        let samples: Vec<u64> = (1..=100).collect();
        let s = FuelStats::from_samples(&samples);
        assert_eq!((s.total, s.p50, s.p99, s.max), (5050, 50, 99, 100));
        let one = FuelStats::from_samples(&[7]);
        assert_eq!((one.p50, one.p99, one.max), (7, 7, 7));
        assert_eq!(FuelStats::from_samples(&[]), FuelStats::default());
    }

    #[test]
    fn runs_count_like_the_samples_they_stand_for() {
        let mut t = FuelTally::default();
        t.add(5, 98);
        t.add(9, 1);
        let mark = t.mark();
        t.add(9, 1);
        t.add(1, 1000);
        t.rewind(mark);
        t.add(100, 1);
        let mut samples = vec![5u64; 98];
        samples.extend([9, 100]);
        assert_eq!(t.stats(), FuelStats::from_samples(&samples));
        assert_eq!((t.stats().p50, t.stats().p99, t.stats().max), (5, 9, 100));
    }

    #[test]
    fn log_appends_lines() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("audit.jsonl");
        let mut a = Audit {
            function: "is_in_constraints_x".into(),
            source_sha256: "00".into(),
            points: 3,
            forbidden: 1,
            allowed: 1,
            errors: 1,
            fuel: FuelStats::default(),
            load_fuel: 0,
            peak_memory_bytes: 0,
            wall_seconds: 0.0,
            time_budget_seconds: 60.0,
            instances: 1,
            outcome: Outcome::Ok,
            message: None,
            output_dropped_bytes: 0,
            tier: crate::TierUsed::Interpreted,
            tier_reason: None,
            box_queries: 0,
            box_fuel: 0,
        };
        append_jsonl(&path, &a).unwrap();
        a.outcome = Outcome::Deadline;
        append_jsonl(&path, &a).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2);
        assert!(lines[0].contains("\"outcome\":\"ok\""));
        assert!(lines[1].contains("\"outcome\":\"deadline\""));
    }
}
