//! The one answer of a planning run, from the planner to the JSON, the printed line,
//! the eval tables and the exit code. "Not found within a budget" and "proved not to
//! exist" are different values, and a path that failed its certificate is never
//! `Found`.

use serde::{Deserialize, Serialize};
use stpr_planner::certified::CertifiedStatus;
use stpr_planner::status::PlanStatus;

use crate::scenario::Expected;

/// How a planning run ended (serialised snake_case as the report's `status`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanOutcome {
    /// A path that passed its certificate.
    Found,
    /// Proved: no path exists on the planning lattice (A*'s open list ran dry).
    Infeasible,
    /// A planner that proves nothing (RRT*) used its budget without reaching the goal.
    NoPathWithinBudget,
    /// The time budget ran out first.
    Timeout,
    /// The start is forbidden or too close to something forbidden; nothing was searched.
    InvalidStart,
    /// The goal is forbidden or too close to something forbidden; nothing was searched.
    InvalidGoal,
    /// A path was returned but its certificate still fails (after the refinement
    /// budget, or at once for the vanilla baseline, which does not refine): it is
    /// reported with its violations and is not an answer.
    Uncertified,
    /// Certified mode: neither a safe path nor infeasibility was proved before a
    /// budget (cells, minimum cell size, time) ran out; the report names the cells.
    Undecided,
}

/// The exit-code table of `stpr plan`, shown by `--help` and README.
pub const EXIT_CODES: &str = "\
Exit codes:
  0  found: a path that passed its certificate
  1  error: a predicate could not be generated or loaded, or another failure
  2  usage: a bad flag, file or field (the message names it)
  3  no valid path, proved: infeasible, invalid_start or invalid_goal
  4  uncertified: a path was returned but its certificate fails (the vanilla
     baseline, or an STPR run whose refinement rounds ran out)
  5  no path, not proved: no_path_within_budget, timeout or undecided

In certified mode (the default when every predicate compiled) found and
infeasible are proofs for the continuous problem (\"proof\": true); in sampled
mode (--sampling random) infeasible is a proof for the planning lattice only.";

impl PlanOutcome {
    /// The outcome of a planner's answer, given whether its path passed the
    /// certificate (`None` when there is no path to certify).
    pub fn from_status(status: &PlanStatus, certified: Option<bool>) -> PlanOutcome {
        match status {
            PlanStatus::Found(_) if certified == Some(true) => PlanOutcome::Found,
            PlanStatus::Found(_) => PlanOutcome::Uncertified,
            PlanStatus::Infeasible { .. } => PlanOutcome::Infeasible,
            PlanStatus::NoPathWithinBudget { .. } => PlanOutcome::NoPathWithinBudget,
            PlanStatus::Timeout { .. } => PlanOutcome::Timeout,
            PlanStatus::InvalidStart { .. } => PlanOutcome::InvalidStart,
            PlanStatus::InvalidGoal { .. } => PlanOutcome::InvalidGoal,
        }
    }

    /// The snake_case name, as in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            PlanOutcome::Found => "found",
            PlanOutcome::Infeasible => "infeasible",
            PlanOutcome::NoPathWithinBudget => "no_path_within_budget",
            PlanOutcome::Timeout => "timeout",
            PlanOutcome::InvalidStart => "invalid_start",
            PlanOutcome::InvalidGoal => "invalid_goal",
            PlanOutcome::Uncertified => "uncertified",
            PlanOutcome::Undecided => "undecided",
        }
    }

    /// True when a path comes with the outcome (certified or not).
    pub fn has_path(self) -> bool {
        matches!(self, PlanOutcome::Found | PlanOutcome::Uncertified)
    }

    /// True when the outcome proves that no valid path exists for this problem (the
    /// lattice's, for A*), or that an endpoint is itself forbidden.
    pub fn proves_no_path(self) -> bool {
        matches!(
            self,
            PlanOutcome::Infeasible | PlanOutcome::InvalidStart | PlanOutcome::InvalidGoal
        )
    }

    /// The paper's success: a certified path for a solvable task; for an unsolvable
    /// one, reporting no path at all (as the paper counts it, a sampling planner's
    /// "none within budget" included). An uncertified path is never a success.
    pub fn success(self, expected: Expected) -> bool {
        match expected {
            Expected::Solvable => self == PlanOutcome::Found,
            Expected::Unsolvable => !self.has_path(),
        }
    }

    /// The process exit code of `stpr plan` (see [`EXIT_CODES`]).
    pub fn exit_code(self) -> u8 {
        match self {
            PlanOutcome::Found => 0,
            PlanOutcome::Infeasible | PlanOutcome::InvalidStart | PlanOutcome::InvalidGoal => 3,
            PlanOutcome::Uncertified => 4,
            PlanOutcome::NoPathWithinBudget | PlanOutcome::Timeout | PlanOutcome::Undecided => 5,
        }
    }
}

impl PlanOutcome {
    /// The outcome of a certified planner's answer, given whether its path passed the
    /// certificate.
    pub fn from_certified(status: &CertifiedStatus, certified: Option<bool>) -> PlanOutcome {
        match status {
            CertifiedStatus::Found { .. } if certified == Some(true) => PlanOutcome::Found,
            CertifiedStatus::Found { .. } => PlanOutcome::Uncertified,
            CertifiedStatus::Infeasible { .. } => PlanOutcome::Infeasible,
            CertifiedStatus::Undecided { .. } => PlanOutcome::Undecided,
            CertifiedStatus::InvalidStart { .. } => PlanOutcome::InvalidStart,
            CertifiedStatus::InvalidGoal { .. } => PlanOutcome::InvalidGoal,
        }
    }
}

impl std::fmt::Display for PlanOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stpr_planner::status::{Plan, Stats};

    fn found() -> PlanStatus {
        PlanStatus::Found(Plan {
            path: vec![],
            length: 0.0,
            stats: Stats::default(),
        })
    }

    #[test]
    fn a_path_that_failed_its_certificate_is_never_found() {
        assert_eq!(
            PlanOutcome::from_status(&found(), Some(false)),
            PlanOutcome::Uncertified
        );
        assert_eq!(
            PlanOutcome::from_status(&found(), None),
            PlanOutcome::Uncertified
        );
        assert_eq!(
            PlanOutcome::from_status(&found(), Some(true)),
            PlanOutcome::Found
        );
        assert!(!PlanOutcome::Uncertified.success(Expected::Solvable));
        assert!(!PlanOutcome::Uncertified.success(Expected::Unsolvable));
    }

    #[test]
    fn a_budget_is_not_a_proof() {
        let s = PlanStatus::NoPathWithinBudget {
            stats: Stats::default(),
        };
        let o = PlanOutcome::from_status(&s, None);
        assert_eq!(o, PlanOutcome::NoPathWithinBudget);
        assert!(!o.proves_no_path());
        assert_ne!(o.exit_code(), PlanOutcome::Infeasible.exit_code());
        assert_eq!(
            serde_json::to_value(o).unwrap(),
            serde_json::json!("no_path_within_budget")
        );
    }

    #[test]
    fn names_exit_codes_and_json_agree() {
        let all = [
            PlanOutcome::Found,
            PlanOutcome::Infeasible,
            PlanOutcome::NoPathWithinBudget,
            PlanOutcome::Timeout,
            PlanOutcome::InvalidStart,
            PlanOutcome::InvalidGoal,
            PlanOutcome::Uncertified,
            PlanOutcome::Undecided,
        ];
        for o in all {
            assert_eq!(
                serde_json::to_value(o).unwrap(),
                serde_json::json!(o.as_str())
            );
            assert!(
                EXIT_CODES.contains(&format!("{}", o.exit_code())),
                "exit code {} of {o} is in the table",
                o.exit_code()
            );
            assert!(EXIT_CODES.contains(o.as_str()), "{o} is in the table");
        }
    }
}
