//! Stage 5: the report of a run, built around its [`PlanOutcome`].

use serde::Serialize;
use stpr_planner::body::Body;
use stpr_planner::certificate::Certificate;
use stpr_planner::geometry::{Aabb, Point};
use stpr_planner::status::PlanStatus;
use stpr_runtime::Audit;

use super::sample::CloudReport;
use super::PlannerKind;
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
    /// How the run ended.
    pub status: PlanOutcome,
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
    pub certificate: Option<Certificate>,
    /// Rounds that added counterexamples and planned again.
    pub refinements: u32,
    /// Static collision elements of the world.
    pub static_shapes: usize,
    /// One per constraint region.
    pub clouds: Vec<CloudReport>,
    /// Expansions (A*) or iterations (RRT*) over all rounds.
    pub expansions: usize,
    /// Seconds per stage.
    pub timings: Timings,
    /// One per predicate: what it cost and how it ended.
    pub audits: Vec<Audit>,
    /// Predicates that could not answer some points (counted as forbidden), and why.
    pub warnings: Vec<String>,
    /// The clouds themselves, for plots and exports.
    #[serde(skip)]
    pub cloud_points: Vec<Vec<Point>>,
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
        PlanOutcome::InvalidStart | PlanOutcome::InvalidGoal => match status {
            PlanStatus::InvalidStart { reason } | PlanStatus::InvalidGoal { reason } => {
                Some(reason.clone())
            }
            _ => None,
        },
    }
}
