//! Stage 1: the generated predicates, each loaded once into the sandbox and seen by
//! the planner as a [`Region`]. Sampling, the certificate and the exports all ask the
//! same handle.

use stpr_planner::geometry::{Aabb, Point};
use stpr_planner::region::{BoxVerdict, Region};
use stpr_runtime::{Audit, Outcome, Predicate, Sandbox, TierUsed};

use crate::generate::Generated;

/// Points handed to the sandbox per call: each call has its own batch budgets (fuel,
/// deadline), so a lattice over a whole house must not go in one piece.
const SLICE: usize = 32_768;

/// A sandboxed predicate seen as a planner region. Errors count as forbidden.
pub struct SandboxRegion {
    /// The constraint's object.
    pub name: String,
    /// The loaded predicate.
    pub predicate: Predicate,
    /// Its declared bounding box.
    pub bbox: Aabb,
}

impl Region for SandboxRegion {
    fn name(&self) -> &str {
        &self.name
    }
    fn classify(&mut self, points: &[Point]) -> Vec<bool> {
        let mut out = Vec::with_capacity(points.len());
        for slice in points.chunks(SLICE) {
            let raw: Vec<[f64; 3]> = slice.iter().map(|p| [p.x, p.y, p.z]).collect();
            out.extend(
                self.predicate
                    .evaluate(&raw)
                    .verdicts
                    .iter()
                    .map(|v| v.is_forbidden_or_error()),
            );
        }
        out
    }
    fn bounding_box(&self) -> Option<Aabb> {
        Some(self.bbox)
    }
    /// Interval evaluation in the sandbox (compiled predicates); Unknown for
    /// interpreted ones and for any box a limit stopped.
    fn classify_boxes(&mut self, boxes: &[Aabb]) -> Vec<BoxVerdict> {
        let raw: Vec<[f64; 6]> = boxes
            .iter()
            .map(|b| [b.min.x, b.max.x, b.min.y, b.max.y, b.min.z, b.max.z])
            .collect();
        self.predicate
            .classify_boxes(&raw)
            .verdicts
            .into_iter()
            .map(|v| match v {
                stpr_runtime::BoxVerdict::Allowed => BoxVerdict::Allowed,
                stpr_runtime::BoxVerdict::Forbidden => BoxVerdict::Forbidden,
                stpr_runtime::BoxVerdict::Unknown => BoxVerdict::Unknown,
            })
            .collect()
    }
}

impl SandboxRegion {
    /// Does the predicate answer box queries (is it on the compiled tier)?
    pub fn answers_boxes(&self) -> bool {
        self.predicate.tier() == TierUsed::Compiled
    }
}

/// Loads every generated predicate once.
pub fn load_regions(
    generated: &[Generated],
    sandbox: &Sandbox,
) -> anyhow::Result<Vec<SandboxRegion>> {
    generated
        .iter()
        .map(|g| {
            let predicate = sandbox
                .load(&g.source, Some(&g.object))
                .map_err(|e| anyhow::anyhow!("{}: {e}", g.object))?;
            Ok(SandboxRegion {
                name: g.object.clone(),
                predicate,
                bbox: Aabb::from_bounds(g.bbox),
            })
        })
        .collect()
}

/// One line per predicate that could not answer some points (they counted as
/// forbidden), saying how many and why.
pub fn warnings(audits: &[Audit]) -> Vec<String> {
    audits
        .iter()
        .filter(|a| a.errors > 0 || a.outcome != Outcome::Ok)
        .map(|a| {
            format!(
                "{}: {} of {} points had no answer and were counted as forbidden ({}: {})",
                a.function,
                a.errors,
                a.points,
                a.outcome,
                a.message.clone().unwrap_or_default()
            )
        })
        .collect()
}
