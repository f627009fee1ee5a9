//! Planning outcomes, modelled on OMPL's PlannerStatus and Nav2's results: "not found
//! yet" and "proved impossible" are different answers.

use std::time::Duration;

use serde::Serialize;

use crate::geometry::Point;

#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    /// A*: nodes expanded. RRT*: iterations.
    pub expansions: usize,
    /// Nodes generated (A*) or in the tree (RRT*).
    pub nodes: usize,
    pub seconds: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    pub path: Vec<Point>,
    pub length: f64,
    pub stats: Stats,
}

#[derive(Clone, Debug, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum PlanStatus {
    Found(Plan),
    /// Proved: no path exists on the search graph (A*'s open list ran dry).
    Infeasible {
        stats: Stats,
    },
    /// A sampling planner used its iteration budget without reaching the goal. It is
    /// not a proof.
    NoPathWithinBudget {
        stats: Stats,
    },
    /// The time budget ran out first.
    Timeout {
        stats: Stats,
    },
    /// The start is inside forbidden space (or too close to it); nothing was searched.
    InvalidStart {
        reason: String,
    },
    InvalidGoal {
        reason: String,
    },
}

impl PlanStatus {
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

pub fn path_length(path: &[Point]) -> f64 {
    path.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

pub(crate) fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}
