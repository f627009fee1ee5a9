//! Stage 5: the report of a run, built around its [`PlanOutcome`].

use serde::Serialize;
use stpr_planner::body::Body;
use stpr_planner::cells::{CellLabel, Rect};
use stpr_planner::certified::{CertifiedStats, CertifiedStatus, SweptCertificate};
use stpr_planner::geometry::{Aabb, Point};
use stpr_planner::sampled_certificate::Certificate;
use stpr_planner::status::PlanStatus;
use stpr_runtime::Audit;

use super::prove::Undecided;
use super::sample::CloudReport;
use super::{PlanMode, PlannerKind};
use crate::outcome::PlanOutcome;
use crate::scenario::Expected;

/// Seconds per stage (the paper's Table 3).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    /// Generation and validation of the predicates (replay lookups offline).
    pub prompting: f64,
    /// Sampling the clouds.
    pub sampling: f64,
    /// Every planning round.
    pub planning: f64,
    /// Every certificate.
    pub certification: f64,
    /// All of it.
    pub total: f64,
}

/// A path's certificate, by kind (`"kind"` in JSON).
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PathCertificate {
    /// Points of the robot's disk along the path asked of every predicate: a check,
    /// not a proof (a region thinner than the points' spacing can slip through).
    Sampled(Certificate),
    /// Boxes covering the body swept along the path, on which interval evaluation
    /// proved every predicate False: a proof.
    Proof(SweptCertificate),
}

impl PathCertificate {
    /// Did the path pass?
    pub fn ok(&self) -> bool {
        match self {
            PathCertificate::Sampled(c) => c.ok,
            PathCertificate::Proof(c) => c.ok,
        }
    }
}

/// Everything a run found, as `stpr plan --json` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct PlanReport {
    /// The scenario's name.
    pub scenario: String,
    /// The scenario's description.
    pub description: String,
    /// A* or RRT*.
    pub planner: PlannerKind,
    /// The robot's body model and its numbers.
    pub body: Body,
    /// The paper's vanilla baseline (constraints ignored while planning).
    pub vanilla: bool,
    /// Points per region.
    pub k: usize,
    /// The run's seed.
    pub seed: u64,
    /// Certified (interval proofs) or sampled (the paper's method).
    pub mode: PlanMode,
    /// How the run ended.
    pub status: PlanOutcome,
    /// True when the outcome is proved for the continuous problem: found, infeasible,
    /// invalid_start or invalid_goal in certified mode.
    pub proof: bool,
    /// Why, in words (the failed certificate, the blocking obstacle, ...).
    pub message: Option<String>,
    /// The path, when one was returned (found or uncertified).
    pub path: Vec<[f64; 3]>,
    /// Its length.
    pub length: Option<f64>,
    /// What the scenario file says the answer should be.
    pub expected: Expected,
    /// The paper's success ([`PlanOutcome::success`]).
    pub success: bool,
    /// The last path's certificate.
    pub certificate: Option<PathCertificate>,
    /// Certified mode: the cells of the decomposition and the box queries asked.
    pub cells: Option<CertifiedStats>,
    /// Certified mode, when undecided: what stands in the way.
    pub undecided: Option<Undecided>,
    /// Rounds that added counterexamples and planned again.
    pub refinements: u32,
    /// Static collision elements of the world.
    pub static_shapes: usize,
    /// One per constraint region.
    pub clouds: Vec<CloudReport>,
    /// Expansions (A*) or iterations (RRT*) over all rounds.
    pub expansions: usize,
    /// What ended the last search before its end (RRT*: `iteration_budget`,
    /// `time_budget` or `cost_converged`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped_by: Option<&'static str>,
    /// Seconds per stage.
    pub timings: Timings,
    /// One per predicate: what it cost and how it ended.
    pub audits: Vec<Audit>,
    /// Predicates that could not answer some points (counted as forbidden), and why.
    pub warnings: Vec<String>,
    /// The clouds themselves, for plots and exports.
    #[serde(skip)]
    pub cloud_points: Vec<Vec<Point>>,
    /// Certified mode: every cell with its label, for the picture of the proof.
    #[serde(skip)]
    pub cell_map: Vec<(Rect, CellLabel)>,
    /// The world's extent.
    #[serde(skip)]
    pub bounds: Aabb,
}

impl PlanReport {
    /// The process exit code of this run.
    pub fn exit_code(&self) -> u8 {
        self.status.exit_code()
    }

    /// "STPR-A*", "vanilla RRT*", ...: the method as the paper names it.
    pub fn method(&self) -> &'static str {
        self.planner.method(self.vanilla)
    }
}

/// The message that goes with an outcome.
pub fn message(
    outcome: PlanOutcome,
    status: &PlanStatus,
    certificate: Option<&Certificate>,
    radius: f64,
    refinements: u32,
) -> Option<String> {
    match outcome {
        PlanOutcome::Found => None,
        PlanOutcome::Uncertified => {
            let c = certificate?;
            let v = c.violations.first()?;
            Some(format!(
                "the certificate failed{}: {} forbidden points of '{}' lie within R = {radius} m of the path (first at ({:.2}, {:.2}, {:.2}), near path point ({:.2}, {:.2}))",
                if refinements > 0 {
                    format!(" after {refinements} refinement rounds")
                } else {
                    String::new()
                },
                c.violations.len(),
                v.object,
                v.point[0],
                v.point[1],
                v.point[2],
                v.near[0],
                v.near[1]
            ))
        }
        PlanOutcome::Infeasible => {
            Some("no path exists on the planning lattice (A*'s open list is exhausted)".into())
        }
        PlanOutcome::NoPathWithinBudget => Some(
            "no path was found within the planner's budget; this proves nothing (RRT* is not complete)"
                .into(),
        ),
        PlanOutcome::Timeout => Some("the time budget ran out before the search ended".into()),
        PlanOutcome::Undecided => None,
        PlanOutcome::InvalidStart | PlanOutcome::InvalidGoal => match status {
            PlanStatus::InvalidStart { reason } | PlanStatus::InvalidGoal { reason } => {
                Some(reason.clone())
            }
            _ => None,
        },
    }
}

/// The message that goes with a certified planner's outcome.
pub fn certified_message(
    outcome: PlanOutcome,
    status: &CertifiedStatus,
    certificate: Option<&SweptCertificate>,
) -> Option<String> {
    match (outcome, status) {
        (PlanOutcome::Found, _) => None,
        (PlanOutcome::Uncertified, _) => certificate.map(|c| {
            format!(
                "the path's swept body could not be proved clear: {} boxes at the minimum size are not allowed by every predicate",
                c.unproved.len()
            )
        }),
        (_, CertifiedStatus::Infeasible { proof }) => Some(format!(
            "proved: no path exists ({} cells reachable from the start, fenced by {} blocked cells{})",
            proof.reachable.len(),
            proof.wall.len(),
            proof
                .wall
                .first()
                .map(|(_, b)| format!("; e.g. {}", blocker_text(b)))
                .unwrap_or_default()
        )),
        (_, CertifiedStatus::Undecided {
            reason,
            mixed_cells,
            min_cell,
        }) => Some(format!(
            "undecided: {reason}; {} undecided cells stand in the way (smallest cell {min_cell:.4} m); a smaller --min-cell may decide it",
            mixed_cells.len()
        )),
        (
            _,
            CertifiedStatus::InvalidStart { reason, blocker }
            | CertifiedStatus::InvalidGoal { reason, blocker },
        ) => Some(match blocker {
            Some(b) => format!("{reason} ({})", blocker_text(b)),
            None => reason.clone(),
        }),
        _ => None,
    }
}

fn blocker_text(b: &stpr_planner::cells::Blocker) -> String {
    use stpr_planner::cells::Blocker;
    match b {
        Blocker::Region { name, forbidden } => format!(
            "'{name}' is proved forbidden on x [{:.3}, {:.3}], y [{:.3}, {:.3}], z [{:.3}, {:.3}]",
            forbidden.min.x,
            forbidden.max.x,
            forbidden.min.y,
            forbidden.max.y,
            forbidden.min.z,
            forbidden.max.z
        ),
        Blocker::Shape { name } => format!("the static shape '{name}'"),
    }
}
