//! Planning outcomes, modelled on OMPL's PlannerStatus and Nav2's results: "not found
//! yet" and "proved impossible" are different answers.

use std::time::Duration;

use serde::Serialize;

use crate::geometry::Point;

#[derive(Clone, Debug, Default, Serialize)]
/// What a search cost.
pub struct Stats {
    /// A*: nodes expanded. RRT*: iterations.
    pub expansions: usize,
    /// Nodes generated (A*) or in the tree (RRT*).
    pub nodes: usize,
    /// Wall-clock time.
    pub seconds: f64,
    /// What ended a search that could have gone on (RRT*: `iteration_budget`,
    /// `time_budget` or `cost_converged`); absent when the search ran to its end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped_by: Option<&'static str>,
}

#[derive(Clone, Debug, Serialize)]
/// A path found.
pub struct Plan {
    /// Waypoints from start to goal; every edge between them was checked.
    pub path: Vec<Point>,
    /// Total length, metres.
    pub length: f64,
    /// What finding it cost.
    pub stats: Stats,
}

#[derive(Clone, Debug, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
/// How planning ended. Each outcome says whether it is a proof.
pub enum PlanStatus {
    /// A path.
    Found(Plan),
    /// Proved: no path exists on the search graph (A*'s open list ran dry).
    Infeasible {
        /// What the search cost.
        stats: Stats,
    },
    /// A sampling planner used its iteration budget without reaching the goal. It is
    /// not a proof.
    NoPathWithinBudget {
        /// What the search cost.
        stats: Stats,
    },
    /// The time budget ran out first.
    Timeout {
        /// What the search cost.
        stats: Stats,
    },
    /// The start is inside forbidden space (or too close to it); nothing was searched.
    InvalidStart {
        /// Which obstacle is too close (its name) and why.
        reason: String,
    },
    /// The goal is inside forbidden space (or too close to it); nothing was searched.
    InvalidGoal {
        /// Which obstacle is too close (its name) and why.
        reason: String,
    },
}

impl PlanStatus {
    /// A stable name for reports (`found`, `infeasible`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            PlanStatus::Found(_) => "found",
            PlanStatus::Infeasible { .. } => "infeasible",
            PlanStatus::NoPathWithinBudget { .. } => "no_path_within_budget",
            PlanStatus::Timeout { .. } => "timeout",
            PlanStatus::InvalidStart { .. } => "invalid_start",
            PlanStatus::InvalidGoal { .. } => "invalid_goal",
        }
    }

    /// What the search cost, when it ran.
    pub fn stats(&self) -> Option<&Stats> {
        match self {
            PlanStatus::Found(p) => Some(&p.stats),
            PlanStatus::Infeasible { stats }
            | PlanStatus::NoPathWithinBudget { stats }
            | PlanStatus::Timeout { stats } => Some(stats),
            PlanStatus::InvalidStart { .. } | PlanStatus::InvalidGoal { .. } => None,
        }
    }

    /// The path, when one was found.
    pub fn plan(&self) -> Option<&Plan> {
        match self {
            PlanStatus::Found(p) => Some(p),
            _ => None,
        }
    }
}

/// The answer for a start or goal too close to something forbidden, naming it; `None`
/// when both are valid. Planners call this before searching.
pub fn check_endpoints(
    checker: &crate::validity::ClearanceChecker,
    start: &Point,
    goal: &Point,
) -> Option<PlanStatus> {
    let why = |what: &str, p: &Point, obstacle: &str| {
        format!(
            "the {what} {:?} is within {} m of {obstacle}",
            p.coords.as_slice(),
            checker.check_radius()
        )
    };
    if let Some(o) = checker.conflict(start) {
        return Some(PlanStatus::InvalidStart {
            reason: why("start", start, o),
        });
    }
    checker.conflict(goal).map(|o| PlanStatus::InvalidGoal {
        reason: why("goal", goal, o),
    })
}

/// Sum of the segment lengths.
pub fn path_length(path: &[Point]) -> f64 {
    path.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

pub(crate) fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}
