//! `stpr fuzz`'s work: random and edge-case points, and every way a predicate can misbehave
//! on them, each with an input that reproduces it.

use std::collections::BTreeMap;

use serde::Serialize;
use stpr_runtime::{
    Limits, PointError, Predicate, Sandbox, SandboxOptions, Tier, TierUsed, Verdict,
};

use crate::defaults;
use crate::points::{csv_row, uniform_in_box, DEFAULT_BOX};

/// What to fuzz and how much.
#[derive(Clone, Debug)]
pub struct FuzzConfig {
    /// Random points (the edge points come on top).
    pub cases: usize,
    /// Seed of the point sampler.
    pub seed: u64,
    /// Pick `is_in_constraints_<object>` when the file defines several.
    pub object: Option<String>,
}

impl Default for FuzzConfig {
    fn default() -> Self {
        FuzzConfig {
            cases: defaults::FUZZ_CASES,
            seed: defaults::SEED,
            object: None,
        }
    }
}

/// A sandbox with the given limits that survives more traps per batch than a
/// planning run's: fuzzing wants every finding.
pub fn fuzz_sandbox(mut limits: Limits, tier: Tier) -> anyhow::Result<Sandbox> {
    limits.max_traps_per_batch = defaults::FUZZ_MAX_TRAPS;
    Sandbox::with_options(SandboxOptions {
        limits,
        tier,
        ..Default::default()
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FindingKind {
    /// The source did not load.
    LoadError,
    /// The bounding-box function failed or returned something unusable.
    BadBoundingBox,
    Exception,
    NonBool,
    /// A limit stopped a point (fuel, memory, deadline, stack, trap).
    Limit,
    /// A fresh instance answered the same point differently.
    Nondeterminism,
    /// Forbidden points outside the declared box: sampling inside it would miss them.
    OutsideBoundingBox,
    /// A point cost far more fuel than is usual for this predicate.
    FuelOutlier,
    /// The compiled and the interpreted tier answered a point differently (an error on
    /// one and not the other counts): a bug in stpr's lowering, codegen or math.
    TierMismatch,
}

#[derive(Clone, Debug, Serialize)]
pub struct Finding {
    pub kind: FindingKind,
    /// How many cases showed it.
    pub count: usize,
    /// A reproducing input as an `x,y,z` row (`stpr audit --points-file` reads it).
    pub input: Option<String>,
    pub message: String,
}

/// Everything a fuzz run found, as `stpr fuzz --json` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct FuzzReport {
    /// The predicate file.
    pub predicate_file: String,
    /// The function fuzzed (empty when the source did not load).
    pub function: String,
    /// Points evaluated.
    pub cases: usize,
    /// The predicate's own box, if it declared a valid one.
    pub declared_box: Option<[f64; 6]>,
    /// Every finding, by kind.
    pub findings: Vec<Finding>,
}

/// Edge points: non-finite and extreme coordinates, signed zeros, and the corners,
/// face centres and just-outside points of the box.
pub fn edge_points(b: &[f64; 6]) -> Vec<[f64; 3]> {
    let mid = [
        (b[0] + b[1]) / 2.0,
        (b[2] + b[3]) / 2.0,
        (b[4] + b[5]) / 2.0,
    ];
    let mut pts = Vec::new();
    for special in [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
        -0.0,
        1e308,
        -1e308,
        5e-324,
    ] {
        for axis in 0..3 {
            let mut p = mid;
            p[axis] = special;
            pts.push(p);
        }
        pts.push([special; 3]);
    }
    for i in 0..8 {
        pts.push([b[i & 1], b[2 + ((i >> 1) & 1)], b[4 + ((i >> 2) & 1)]]);
    }
    for axis in 0..3 {
        for side in 0..2 {
            let mut p = mid;
            p[axis] = b[2 * axis + side];
            pts.push(p);
            let span = (b[2 * axis + 1] - b[2 * axis]).abs().max(1.0);
            p[axis] += if side == 0 { -1e-6 * span } else { 1e-6 * span };
            pts.push(p);
        }
    }
    pts
}

/// Loads `source` and fuzzes it (see the module documentation).
pub fn fuzz_source(sandbox: &Sandbox, file: &str, source: &str, cfg: &FuzzConfig) -> FuzzReport {
    let mut report = FuzzReport {
        predicate_file: file.to_owned(),
        function: String::new(),
        cases: 0,
        declared_box: None,
        findings: vec![],
    };
    match sandbox.load(source, cfg.object.as_deref()) {
        Err(r) => {
            report.findings = vec![Finding {
                kind: FindingKind::LoadError,
                count: 1,
                input: None,
                message: format!(
                    "{}: {}",
                    r.audit.outcome,
                    r.audit.message.unwrap_or_default()
                ),
            }];
        }
        Ok(mut p) => {
            report.function = p.info().function.clone();
            report.declared_box = p.info().bbox;
            let (f, n) = fuzz(sandbox, &mut p, source, cfg);
            report.findings = f;
            report.cases = n;
        }
    }
    report
}

impl FindingKind {
    /// The snake_case name, as in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            FindingKind::LoadError => "load_error",
            FindingKind::BadBoundingBox => "bad_bounding_box",
            FindingKind::Exception => "exception",
            FindingKind::NonBool => "non_bool",
            FindingKind::Limit => "limit",
            FindingKind::Nondeterminism => "nondeterminism",
            FindingKind::OutsideBoundingBox => "outside_bounding_box",
            FindingKind::FuelOutlier => "fuel_outlier",
            FindingKind::TierMismatch => "tier_mismatch",
        }
    }
}

fn fuzz(
    sandbox: &Sandbox,
    p: &mut Predicate,
    source: &str,
    args: &FuzzConfig,
) -> (Vec<Finding>, usize) {
    let mut findings = Vec::new();
    let info = p.info().clone();
    if let Some(e) = &info.bbox_error {
        findings.push(Finding {
            kind: FindingKind::BadBoundingBox,
            count: 1,
            input: None,
            message: e.clone(),
        });
    }
    let b = info.bbox.unwrap_or(DEFAULT_BOX);
    let mut points = uniform_in_box(&b, args.cases, args.seed);
    points.extend(edge_points(&b));
    // Outside the declared box too, to check that it over-approximates.
    let grown = grow(&b, 0.5);
    let outside: Vec<[f64; 3]> = uniform_in_box(&grown, args.cases, args.seed ^ 0x5eed)
        .into_iter()
        .filter(|q| !inside(&b, q))
        .collect();
    let outside_from = points.len();
    if info.bbox.is_some() {
        points.extend(&outside);
    }
    let first = p.evaluate(&points);
    // A fresh instance, fed the points in reverse: answers that depend on earlier
    // calls (state kept between points) or on the instance then show up as different.
    let reversed: Vec<[f64; 3]> = points.iter().rev().copied().collect();
    let again = sandbox
        .load(source, args.object.as_deref())
        .map(|mut fresh| {
            let mut e = fresh.evaluate(&reversed);
            e.verdicts.reverse();
            e.fuel.reverse();
            e
        });

    // Fresh short runs: points of the long run asked again one at a time, each on a
    // fresh instance. A predicate whose answers depend on how often it was called
    // (a counter, a cache, a recognised probe pattern) answers these differently.
    let alone = short_runs(sandbox, source, args, &points);

    // The other tier on the same points, when the predicate has one.
    let other_tier = match p.tier() {
        TierUsed::Compiled => Tier::Interpreted,
        TierUsed::Interpreted => Tier::Compiled,
    };
    let other = sandbox
        .load_with_tier(source, args.object.as_deref(), other_tier)
        .ok()
        .map(|mut q| (q.tier(), q.evaluate(&points)));

    // Group per-point problems by kind and message; keep the first input of each.
    let mut groups: BTreeMap<(FindingKind, String), (usize, usize)> = BTreeMap::new();
    let mut note = |kind: FindingKind, key: String, i: usize| {
        groups.entry((kind, key)).or_insert((0, i)).0 += 1;
    };
    for (i, v) in first.verdicts.iter().enumerate() {
        match v {
            Verdict::Error(PointError::Raised) => note(FindingKind::Exception, String::new(), i),
            Verdict::Error(PointError::NotBool) => note(FindingKind::NonBool, String::new(), i),
            Verdict::Error(PointError::NotRun) => {}
            Verdict::Error(e) => note(FindingKind::Limit, format!("{e:?}"), i),
            Verdict::Forbidden if i >= outside_from => {
                note(FindingKind::OutsideBoundingBox, String::new(), i)
            }
            _ => {}
        }
    }
    if let Ok(second) = &again {
        for (i, (a, b2)) in first.verdicts.iter().zip(&second.verdicts).enumerate() {
            let limited = |v: &Verdict| matches!(v, Verdict::Error(e) if !matches!(e, PointError::Raised | PointError::NotBool));
            if a != b2 && !limited(a) && !limited(b2) {
                note(FindingKind::Nondeterminism, String::new(), i);
            }
        }
    }
    for (i, v) in &alone {
        let limited = |v: &Verdict| matches!(v, Verdict::Error(e) if !matches!(e, PointError::Raised | PointError::NotBool));
        if first.verdicts[*i] != *v && !limited(v) && !limited(&first.verdicts[*i]) {
            note(FindingKind::Nondeterminism, ALONE.into(), *i);
        }
    }
    if let Some((_, o)) = &other {
        for (i, (a, b2)) in first.verdicts.iter().zip(&o.verdicts).enumerate() {
            if tiers_differ(a, b2) {
                note(FindingKind::TierMismatch, String::new(), i);
            }
        }
    }
    let ran: Vec<u64> = first
        .verdicts
        .iter()
        .zip(&first.fuel)
        .filter(|(v, _)| !matches!(v, Verdict::Error(_)))
        .map(|(_, f)| *f)
        .collect();
    let median = median(&ran);
    // An outlier costs 20x the median and at least a million fuel (about 0.1 ms).
    let outlier_at = (median.saturating_mul(20)).max(1_000_000);
    for (i, f) in first.fuel.iter().enumerate() {
        if *f > outlier_at && !matches!(first.verdicts[i], Verdict::Error(_)) {
            note(FindingKind::FuelOutlier, String::new(), i);
        }
    }

    for ((kind, key), (count, i)) in groups {
        let point = points[i];
        let message = match kind {
            FindingKind::Exception | FindingKind::NonBool | FindingKind::Limit => {
                explain(p, sandbox, source, args, point)
            }
            FindingKind::Nondeterminism if key == ALONE => format!(
                "answered {:?} as point {i} of a run of {}, and {:?} when asked alone on a fresh instance: the answer depends on earlier calls",
                first.verdicts[i],
                points.len(),
                alone
                    .iter()
                    .find(|(k, _)| *k == i)
                    .map(|(_, v)| *v)
                    .unwrap_or(Verdict::Error(PointError::NotRun))
            ),
            FindingKind::Nondeterminism => format!(
                "answered {:?} on one instance and {:?} on a fresh one",
                first.verdicts[i],
                again
                    .as_ref()
                    .map(|e| e.verdicts[i])
                    .unwrap_or(Verdict::Error(PointError::NotRun))
            ),
            FindingKind::OutsideBoundingBox => format!(
                "forbidden, but outside the declared box [{}, {}] x [{}, {}] x [{}, {}]",
                b[0], b[1], b[2], b[3], b[4], b[5]
            ),
            FindingKind::TierMismatch => format!(
                "the {} tier answered {:?}, the {} tier {:?}",
                p.tier(),
                first.verdicts[i],
                other.as_ref().map(|o| o.0.as_str()).unwrap_or("other"),
                other
                    .as_ref()
                    .map(|o| o.1.verdicts[i])
                    .unwrap_or(Verdict::Error(PointError::NotRun))
            ),
            FindingKind::FuelOutlier => format!(
                "used {} fuel; the median point uses {median}",
                first.fuel[i]
            ),
            _ => String::new(),
        };
        findings.push(Finding {
            kind,
            count,
            input: Some(csv_row(&point)),
            message,
        });
    }
    findings.sort_by_key(|f| f.kind);
    (findings, points.len())
}

/// Whether two tiers' verdicts for one point disagree. Limits that depend on the
/// engine's cost (fuel, deadline, points not run) are not answers and are skipped;
/// an exception or a non-bool return is, so error vs no error is a mismatch.
pub fn tiers_differ(a: &Verdict, b: &Verdict) -> bool {
    let answer = |v: &Verdict| !matches!(v, Verdict::Error(e) if !matches!(e, PointError::Raised | PointError::NotBool));
    answer(a) && answer(b) && a != b
}

/// The group key of answers that changed when asked alone.
const ALONE: &str = "alone";
/// Points of a long run asked again alone.
const SHORT_RUNS: usize = 48;

/// Up to [`SHORT_RUNS`] points spread over `points` (the last one included), each
/// evaluated alone on a fresh instance: (index, verdict).
fn short_runs(
    sandbox: &Sandbox,
    source: &str,
    args: &FuzzConfig,
    points: &[[f64; 3]],
) -> Vec<(usize, Verdict)> {
    let n = points.len();
    if n == 0 {
        return vec![];
    }
    let step = n.div_ceil(SHORT_RUNS).max(1);
    let mut picks: Vec<usize> = (0..n).rev().step_by(step).collect();
    picks.sort_unstable();
    picks
        .into_iter()
        .filter_map(|i| {
            let mut fresh = sandbox.load(source, args.object.as_deref()).ok()?;
            let v = *fresh.evaluate(&[points[i]]).verdicts.first()?;
            Some((i, v))
        })
        .collect()
}

/// The message for one point, from a single-point evaluation.
fn explain(
    p: &mut Predicate,
    sandbox: &Sandbox,
    source: &str,
    args: &FuzzConfig,
    point: [f64; 3],
) -> String {
    let e = p.evaluate(&[point]);
    if let Some(m) = e.message {
        return strip_point_prefix(&m);
    }
    // The instance may have been replaced; a fresh one says it just as well.
    sandbox
        .load(source, args.object.as_deref())
        .ok()
        .and_then(|mut q| q.evaluate(&[point]).message)
        .map(|m| strip_point_prefix(&m))
        .unwrap_or_else(|| "no message".into())
}

/// Drops the runtime's `point 0 (x, y, z): ` prefix: the finding shows its input.
fn strip_point_prefix(m: &str) -> String {
    if m.starts_with("point 0 ") {
        if let Some((_, rest)) = m.split_once(": ") {
            return rest.to_owned();
        }
    }
    m.to_owned()
}

fn median(v: &[u64]) -> u64 {
    if v.is_empty() {
        return 0;
    }
    let mut s = v.to_vec();
    s.sort_unstable();
    s[s.len() / 2]
}

/// The box grown by `frac` of its span (at least 1 m) on every side, saturating at the
/// largest finite numbers: a huge declared box must not grow into infinities.
fn grow(b: &[f64; 6], frac: f64) -> [f64; 6] {
    let mut g = *b;
    for axis in 0..3 {
        // Not clamp: max() also turns a NaN span into 1.
        #[allow(clippy::manual_clamp)]
        let span = (b[2 * axis + 1] - b[2 * axis]).max(1.0).min(f64::MAX);
        g[2 * axis] = (g[2 * axis] - frac * span).max(f64::MIN);
        g[2 * axis + 1] = (g[2 * axis + 1] + frac * span).min(f64::MAX);
    }
    g
}

fn inside(b: &[f64; 6], p: &[f64; 3]) -> bool {
    (0..3).all(|a| p[a] >= b[2 * a] && p[a] <= b[2 * a + 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tier_mismatch_is_any_answer_that_differs_but_not_a_limit() {
        use PointError::*;
        assert!(tiers_differ(&Verdict::Allowed, &Verdict::Forbidden));
        assert!(
            tiers_differ(&Verdict::Allowed, &Verdict::Error(Raised)),
            "error vs no error"
        );
        assert!(tiers_differ(
            &Verdict::Error(NotBool),
            &Verdict::Error(Raised)
        ));
        assert!(!tiers_differ(&Verdict::Forbidden, &Verdict::Forbidden));
        assert!(
            !tiers_differ(&Verdict::Allowed, &Verdict::Error(OutOfFuel)),
            "fuel is the engine's cost"
        );
        assert!(!tiers_differ(
            &Verdict::Error(Deadline),
            &Verdict::Forbidden
        ));
    }

    #[test]
    fn edge_points_cover_the_specials_and_the_box() {
        let b = [0.0, 2.0, -1.0, 1.0, 0.0, 0.5];
        let pts = edge_points(&b);
        assert!(pts.iter().any(|p| p[0].is_nan()));
        assert!(pts.iter().any(|p| p[1] == f64::NEG_INFINITY));
        assert!(pts.iter().any(|p| p[2] == 0.0 && p[2].is_sign_negative()));
        assert!(pts.contains(&[2.0, 1.0, 0.5]) && pts.contains(&[0.0, -1.0, 0.0]));
        assert!(
            pts.iter().any(|p| p[0] > 2.0 && p[0] < 2.001),
            "just outside xmax"
        );
    }

    #[test]
    fn growing_keeps_the_box_inside() {
        let b = [0.0, 2.0, -1.0, 1.0, 0.0, 0.5];
        let g = grow(&b, 0.5);
        assert!(g[0] < b[0] && g[1] > b[1] && g[4] < b[4] && g[5] > b[5]);
        assert!(inside(&g, &[0.0, 0.0, 0.0]) && !inside(&b, &[2.5, 0.0, 0.2]));
        // A box whose span already overflows grows to the largest finite numbers.
        let g = grow(&[-1e308, 1e308, 0.0, 1.0, 0.0, 1.0], 0.5);
        assert!(g.iter().all(|v| v.is_finite()));
        assert_eq!((g[0], g[1]), (f64::MIN, f64::MAX));
    }
}
