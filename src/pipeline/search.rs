//! Stage 3: one planning round: the exact static world plus the clouds as they are
//! now, then A* or RRT*.

use stpr_planner::astar::{self, Connectivity, GridProblem};
use stpr_planner::body::Body;
use stpr_planner::geometry::{Aabb, Point};
use stpr_planner::index::default_index;
use stpr_planner::rrtstar::{self, RrtProblem, RrtStarConfig};
use stpr_planner::sampling::LatticeSampler;
use stpr_planner::status::PlanStatus;
use stpr_planner::validity::{ClearanceChecker, Cloud, Coverage};
use stpr_planner::world::World;

use super::{PlanOptions, PlannerKind};
use crate::scenario::{BodyModel, Scenario};

/// RRT*'s extension step, metres.
const RRT_STEP: f64 = 0.5;
/// RRT* reaches the goal within this much at least (its samples are continuous).
const RRT_MIN_GOAL_TOLERANCE: f64 = 0.1;

/// The fixed inputs of every planning round of one run.
pub struct Problem {
    /// Start at the planning height.
    pub start: Point,
    /// Goal at the planning height.
    pub goal: Point,
    /// The world's extent, where the lattice and RRT* sample.
    pub bounds: Aabb,
    /// The robot's body.
    pub body: Body,
    /// Spacing of edge checks.
    pub edge_step: f64,
    /// Planning height.
    pub height: f64,
    /// Lattice spacing of A*.
    pub resolution: f64,
    /// How near the goal counts as reaching it.
    pub goal_tolerance: f64,
}

impl Problem {
    /// The problem a scenario poses in its world, with the scenario's body model or
    /// the one given.
    pub fn new(s: &Scenario, world: &World, body: Option<BodyModel>) -> Problem {
        let bounds = world
            .bounds()
            .unwrap_or_else(|| Aabb::from_bounds(crate::points::DEFAULT_BOX));
        let h = s.planning_height;
        Problem {
            start: Point::new(s.start[0], s.start[1], h),
            goal: Point::new(s.goal[0], s.goal[1], h),
            bounds,
            body: s.body(body),
            edge_step: s.resolution.min(s.robot_radius),
            height: h,
            resolution: s.resolution,
            goal_tolerance: s.goal_tolerance,
        }
    }

    /// The robot radius.
    pub fn radius(&self) -> f64 {
        self.body.radius()
    }

    /// How far (horizontally) a forbidden point can be from a state and still block
    /// it: the clearance check's radius.
    pub fn reach(&self) -> f64 {
        self.checker().check_radius()
    }

    /// The heights where a forbidden point can block a state.
    pub fn z_band(&self) -> (f64, f64) {
        self.checker().z_band(self.height)
    }

    fn checker(&self) -> ClearanceChecker {
        ClearanceChecker::with_body(self.body, self.edge_step)
    }

    /// The static world, exact, in a checker of its own.
    pub fn static_checker(&self, world: &World) -> ClearanceChecker {
        let b = &self.bounds;
        let mut ck = self.checker().with_bounds(Aabb::from_bounds([
            b.min.x,
            b.max.x,
            b.min.y,
            b.max.y,
            b.min.z.min(self.height),
            b.max.z.max(self.height),
        ]));
        for c in &world.collisions {
            ck.add_shape(c.name.clone(), c.shape.clone());
        }
        ck
    }
}

/// Adds the clouds (named after their regions) to a static checker.
pub fn with_clouds(
    mut ck: ClearanceChecker,
    clouds: &[Vec<Point>],
    names: &[String],
    lattice: Option<f64>,
) -> ClearanceChecker {
    for (pts, name) in clouds.iter().zip(names) {
        if pts.is_empty() {
            continue;
        }
        ck.add_cloud(Cloud {
            name: name.clone(),
            index: default_index(pts, ck.check_radius()),
            coverage: match lattice {
                Some(spacing) => Coverage::Covered {
                    radius: LatticeSampler { spacing }.covering_radius(),
                },
                None => Coverage::Random,
            },
        });
    }
    ck
}

/// One search with the chosen planner.
pub fn search(p: &Problem, ck: &ClearanceChecker, opts: &PlanOptions) -> PlanStatus {
    match opts.planner {
        PlannerKind::Astar => astar::plan(
            &GridProblem {
                start: p.start,
                goal: p.goal,
                // The lattice runs through the start: the goal may sit between nodes.
                goal_tolerance: p
                    .goal_tolerance
                    .max(p.resolution * std::f64::consts::FRAC_1_SQRT_2),
                resolution: p.resolution,
                bounds: p.bounds,
                connectivity: Connectivity::Eight,
                time_budget: None,
            },
            ck,
        ),
        PlannerKind::Rrtstar => {
            let (problem, cfg) = rrt_setup(p, opts);
            rrtstar::plan(&problem, &cfg, ck)
        }
    }
}

/// RRT*'s problem and settings for a run: the plane at the planning height, the goal
/// within the scenario's tolerance (at least [`RRT_MIN_GOAL_TOLERANCE`]), the run's
/// seed and iteration budget.
pub fn rrt_setup(p: &Problem, opts: &PlanOptions) -> (RrtProblem, RrtStarConfig) {
    let b = &p.bounds;
    (
        RrtProblem {
            start: p.start,
            goal: p.goal,
            goal_tolerance: p.goal_tolerance.max(RRT_MIN_GOAL_TOLERANCE),
            bounds: Aabb::from_bounds([b.min.x, b.max.x, b.min.y, b.max.y, p.height, p.height]),
        },
        RrtStarConfig {
            step: RRT_STEP,
            max_iterations: opts.rrt_iterations,
            seed: opts.seed,
            ..Default::default()
        },
    )
}

/// Expansions (A*) or iterations (RRT*) the search spent.
pub fn expansions(status: &PlanStatus) -> usize {
    match status {
        PlanStatus::Found(p) => p.stats.expansions,
        PlanStatus::Infeasible { stats }
        | PlanStatus::NoPathWithinBudget { stats }
        | PlanStatus::Timeout { stats } => stats.expansions,
        PlanStatus::InvalidStart { .. } | PlanStatus::InvalidGoal { .. } => 0,
    }
}
