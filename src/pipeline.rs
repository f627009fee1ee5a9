//! The whole STPR pipeline for one scenario: predicates (generated, then sandboxed),
//! point clouds, planning, and a certificate that re-checks the returned path against
//! the exact predicates. A path that slips between samples is refined away, never
//! reported as valid.

use std::time::Instant;

use serde::Serialize;
use stpr_planner::astar::{self, Connectivity, GridProblem};
use stpr_planner::geometry::{Aabb, Point};
use stpr_planner::index::default_index;
use stpr_planner::region::Region;
use stpr_planner::rrtstar::{self, RrtProblem, RrtStarConfig};
use stpr_planner::sampling::{rejection_sample, LatticeSampler};
use stpr_planner::status::PlanStatus;
use stpr_planner::validity::{ClearanceChecker, Cloud, Coverage};
use stpr_planner::world::World;
use stpr_runtime::{Audit, Predicate, Sandbox};

use crate::generate::Generated;
use crate::scenario::{Expected, Scenario};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PlannerKind {
    Astar,
    Rrtstar,
}

#[derive(Clone, Debug)]
pub struct PlanOptions {
    pub planner: PlannerKind,
    /// Points kept per constraint region (the paper's K).
    pub k: usize,
    pub seed: u64,
    /// The paper's vanilla baseline: plan around static obstacles only (the path is
    /// still certified against the constraints, to show what it violates).
    pub no_constraints: bool,
    pub rrt_iterations: usize,
    /// Sample constraint regions on a lattice of this spacing instead of K random
    /// points; the clearance check then adds the lattice's covering radius (see the
    /// planner's validity module for what that guarantees).
    pub lattice: Option<f64>,
    /// Refinement rounds: certificate counterexamples added to the clouds, replanned.
    pub max_refinements: u32,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            planner: PlannerKind::Astar,
            k: 1000,
            seed: 0,
            no_constraints: false,
            rrt_iterations: 20_000,
            lattice: None,
            max_refinements: 8,
        }
    }
}

/// A sandboxed predicate seen as a planner region. Errors count as forbidden.
pub struct SandboxRegion {
    pub name: String,
    pub predicate: Predicate,
    pub bbox: Aabb,
}

impl Region for SandboxRegion {
    fn name(&self) -> &str {
        &self.name
    }
    fn classify(&mut self, points: &[Point]) -> Vec<bool> {
        // The sandbox's batch limits (fuel, deadline) are per call: big requests (a
        // lattice over a whole house) go in slices so that each gets its own budget.
        let mut out = Vec::with_capacity(points.len());
        for slice in points.chunks(32_768) {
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
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    pub prompting: f64,
    pub sampling: f64,
    pub planning: f64,
    pub certification: f64,
    pub total: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Violation {
    pub object: String,
    /// The forbidden point found within the robot radius of the path.
    pub point: [f64; 3],
    /// The path point it is near.
    pub near: [f64; 3],
}

#[derive(Clone, Debug, Serialize)]
pub struct Certificate {
    /// True when no checked point within R of the path is forbidden.
    pub ok: bool,
    pub checked_points: usize,
    /// Path samples are at most this far apart; each is checked with a disk of radius R.
    pub spacing: f64,
    pub violations: Vec<Violation>,
}

#[derive(Clone, Debug, Serialize)]
pub struct CloudReport {
    pub object: String,
    pub points: usize,
    pub tried: usize,
    pub budget_exhausted: bool,
    pub added_by_refinement: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct PlanReport {
    pub scenario: String,
    pub description: String,
    pub planner: PlannerKind,
    pub vanilla: bool,
    pub k: usize,
    pub seed: u64,
    /// found | infeasible | timeout | invalid_start | invalid_goal | error
    pub status: String,
    pub message: Option<String>,
    pub path: Vec<[f64; 3]>,
    pub length: Option<f64>,
    pub expected: Expected,
    /// The paper's success: a certified path for a solvable task, or a reported
    /// nonexistence for an unsolvable one.
    pub success: bool,
    pub certificate: Option<Certificate>,
    pub refinements: u32,
    pub static_shapes: usize,
    pub clouds: Vec<CloudReport>,
    pub expansions: usize,
    pub timings: Timings,
    pub audits: Vec<Audit>,
    /// Predicates that could not answer some points (counted as forbidden), and why.
    pub warnings: Vec<String>,
    #[serde(skip)]
    pub cloud_points: Vec<Vec<Point>>,
    #[serde(skip)]
    pub bounds: Option<Aabb>,
}

fn arr(p: &Point) -> [f64; 3] {
    [p.x, p.y, p.z]
}

/// Points of the robot's footprint (radius `r`) around `c` at the planning height.
fn footprint(c: &Point, r: f64) -> Vec<Point> {
    let mut v = vec![*c];
    for (frac, n) in [(1.0 / 3.0, 8), (2.0 / 3.0, 16), (1.0, 24)] {
        for i in 0..n {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            v.push(Point::new(
                c.x + r * frac * a.cos(),
                c.y + r * frac * a.sin(),
                c.z,
            ));
        }
    }
    v
}

/// Checks the path against the exact predicates: samples at most R/2 apart, each with
/// a 49-point disk of radius R.
pub fn certify(path: &[Point], regions: &mut [SandboxRegion], r: f64) -> Certificate {
    let spacing = r / 2.0;
    let mut samples = Vec::new();
    for w in path.windows(2) {
        let n = ((w[1] - w[0]).norm() / spacing).ceil().max(1.0) as usize;
        for i in 0..n {
            samples.push(w[0] + (w[1] - w[0]) * (i as f64 / n as f64));
        }
    }
    if let Some(last) = path.last() {
        samples.push(*last);
    }
    let mut points = Vec::new();
    let mut owner = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        for p in footprint(s, r) {
            points.push(p);
            owner.push(i);
        }
    }
    let mut violations = Vec::new();
    for reg in regions.iter_mut() {
        let verdicts = reg.classify(&points);
        for (k, f) in verdicts.iter().enumerate() {
            if *f {
                violations.push(Violation {
                    object: reg.name.clone(),
                    point: arr(&points[k]),
                    near: arr(&samples[owner[k]]),
                });
            }
        }
    }
    Certificate {
        ok: violations.is_empty(),
        checked_points: points.len() * regions.len(),
        spacing,
        violations,
    }
}

pub fn run(
    s: &Scenario,
    world: &World,
    generated: &[Generated],
    prompting_seconds: f64,
    sandbox: &Sandbox,
    opts: &PlanOptions,
) -> anyhow::Result<PlanReport> {
    let started = Instant::now();
    let mut timings = Timings {
        prompting: prompting_seconds,
        ..Default::default()
    };
    let bounds = world
        .bounds()
        .unwrap_or_else(|| Aabb::from_bounds([-10.0, 10.0, -10.0, 10.0, 0.0, 2.0]));
    let h = s.planning_height;
    let r = s.robot_radius;
    let edge_step = s.resolution.min(r);
    // The static world, exact; each planning round adds the clouds as they are then.
    let static_checker = || {
        let mut ck = ClearanceChecker::new(r, edge_step).with_bounds(Aabb::from_bounds([
            bounds.min.x,
            bounds.max.x,
            bounds.min.y,
            bounds.max.y,
            bounds.min.z.min(h),
            bounds.max.z.max(h),
        ]));
        for c in &world.collisions {
            ck.add_shape(c.name.clone(), c.shape.clone());
        }
        ck
    };
    let band = ClearanceChecker::new(r, edge_step).check_radius();

    // Sandboxed regions, one fresh instance per predicate.
    let mut regions = Vec::new();
    for g in generated {
        let predicate = sandbox
            .load(&g.source, Some(&g.object))
            .map_err(|e| anyhow::anyhow!("{}: {e}", g.object))?;
        regions.push(SandboxRegion {
            name: g.object.clone(),
            predicate,
            bbox: Aabb::from_bounds(g.bbox),
        });
    }

    // Sampling: only the part of each box that can come within reach of the robot in
    // the planning plane matters.
    let t = Instant::now();
    let mut clouds: Vec<Vec<Point>> = Vec::new();
    let mut cloud_reports = Vec::new();
    if !opts.no_constraints {
        for (i, reg) in regions.iter_mut().enumerate() {
            let b = reg.bbox;
            let clipped = Aabb::from_bounds([
                b.min.x.max(bounds.min.x - band),
                b.max.x.min(bounds.max.x + band),
                b.min.y.max(bounds.min.y - band),
                b.max.y.min(bounds.max.y + band),
                b.min.z.max(h - band),
                b.max.z.min(h + band),
            ]);
            let empty = (0..3).any(|a| clipped.min[a] > clipped.max[a]);
            let sample = if empty {
                stpr_planner::sampling::RegionSample {
                    points: vec![],
                    tried: 0,
                    budget_exhausted: false,
                }
            } else if let Some(spacing) = opts.lattice {
                let l = LatticeSampler { spacing };
                stpr_planner::sampling::RegionSample {
                    tried: l.nodes(&clipped).len(),
                    points: l.sample(reg, &clipped),
                    budget_exhausted: false,
                }
            } else {
                rejection_sample(
                    reg,
                    &clipped,
                    opts.k,
                    200 * opts.k.max(1),
                    opts.seed.wrapping_add(i as u64),
                )
            };
            cloud_reports.push(CloudReport {
                object: reg.name.clone(),
                points: sample.points.len(),
                tried: sample.tried,
                budget_exhausted: sample.budget_exhausted,
                added_by_refinement: 0,
            });
            clouds.push(sample.points);
        }
    }
    timings.sampling = t.elapsed().as_secs_f64();

    let start = Point::new(s.start[0], s.start[1], h);
    let goal = Point::new(s.goal[0], s.goal[1], h);
    let mut refinements = 0;
    let mut expansions = 0;
    let (status, certificate) = loop {
        let mut ck = static_checker();
        for (i, pts) in clouds.iter().enumerate() {
            ck.add_cloud(Cloud {
                name: regions[i].name.clone(),
                index: default_index(pts, ck.check_radius()),
                coverage: match opts.lattice {
                    Some(spacing) => Coverage::Covered {
                        radius: LatticeSampler { spacing }.covering_radius(),
                    },
                    None => Coverage::Random,
                },
            });
        }
        let t = Instant::now();
        let status = match opts.planner {
            PlannerKind::Astar => astar::plan(
                &GridProblem {
                    start,
                    goal,
                    goal_tolerance: s
                        .goal_tolerance
                        .max(s.resolution * std::f64::consts::FRAC_1_SQRT_2),
                    resolution: s.resolution,
                    bounds,
                    connectivity: Connectivity::Eight,
                    time_budget: None,
                },
                &ck,
            ),
            PlannerKind::Rrtstar => rrtstar::plan(
                &RrtProblem {
                    start,
                    goal,
                    goal_tolerance: s.goal_tolerance.max(0.1),
                    bounds: Aabb::from_bounds([
                        bounds.min.x,
                        bounds.max.x,
                        bounds.min.y,
                        bounds.max.y,
                        h,
                        h,
                    ]),
                },
                &RrtStarConfig {
                    step: 0.5,
                    max_iterations: opts.rrt_iterations,
                    seed: opts.seed,
                    ..Default::default()
                },
                &ck,
            ),
        };
        timings.planning += t.elapsed().as_secs_f64();
        match &status {
            PlanStatus::Found(p) => expansions += p.stats.expansions,
            PlanStatus::Infeasible { stats }
            | PlanStatus::NoPathWithinBudget { stats }
            | PlanStatus::Timeout { stats } => expansions += stats.expansions,
            _ => {}
        }
        let Some(plan) = status.plan() else {
            break (status, None);
        };
        let t = Instant::now();
        let cert = certify(&plan.path, &mut regions, r);
        timings.certification += t.elapsed().as_secs_f64();
        if cert.ok || opts.no_constraints || refinements >= opts.max_refinements {
            break (status, Some(cert));
        }
        // Counterexamples are real forbidden points: add them and plan again.
        refinements += 1;
        for v in &cert.violations {
            if let Some(i) = regions.iter().position(|reg| reg.name == v.object) {
                clouds[i].push(Point::new(v.point[0], v.point[1], v.point[2]));
                cloud_reports[i].added_by_refinement += 1;
                cloud_reports[i].points += 1;
            }
        }
    };
    timings.total = started.elapsed().as_secs_f64() + prompting_seconds;

    let certified = certificate.as_ref().is_some_and(|c| c.ok);
    let (name, message) = match &status {
        PlanStatus::Found(_) if certified => ("found".to_owned(), None),
        PlanStatus::Found(_) => {
            let c = certificate.as_ref().unwrap();
            let v = &c.violations[0];
            (
                "found".to_owned(),
                Some(format!(
                    "the certificate failed: {} forbidden points of '{}' lie within R = {r} m of the path (first at ({:.2}, {:.2}, {:.2}), near path point ({:.2}, {:.2}))",
                    c.violations.len(),
                    v.object,
                    v.point[0],
                    v.point[1],
                    v.point[2],
                    v.near[0],
                    v.near[1]
                )),
            )
        }
        PlanStatus::Infeasible { .. } => (
            "infeasible".to_owned(),
            Some("no path exists on the planning lattice (A*'s open list is exhausted)".into()),
        ),
        PlanStatus::NoPathWithinBudget { .. } => (
            "infeasible".to_owned(),
            Some("RRT* found no path within its iteration budget (not a proof)".into()),
        ),
        PlanStatus::Timeout { .. } => ("timeout".to_owned(), None),
        PlanStatus::InvalidStart { reason } => ("invalid_start".to_owned(), Some(reason.clone())),
        PlanStatus::InvalidGoal { reason } => ("invalid_goal".to_owned(), Some(reason.clone())),
    };
    let found_certified = name == "found" && certified;
    let success = match s.expected {
        Expected::Solvable => found_certified,
        Expected::Unsolvable => name != "found",
    };
    let plan = status.plan();
    let audits: Vec<Audit> = regions.iter().map(|r| r.predicate.audit()).collect();
    Ok(PlanReport {
        scenario: s.name.clone(),
        description: s.description.clone(),
        planner: opts.planner,
        vanilla: opts.no_constraints,
        k: opts.k,
        seed: opts.seed,
        status: name,
        message,
        path: plan
            .map(|p| p.path.iter().map(arr).collect())
            .unwrap_or_default(),
        length: plan.map(|p| p.length),
        expected: s.expected,
        success,
        certificate,
        refinements,
        static_shapes: world.collisions.len(),
        clouds: cloud_reports,
        expansions,
        timings,
        warnings: audits
            .iter()
            .filter(|a| a.errors > 0 || a.outcome != stpr_runtime::Outcome::Ok)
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
            .collect(),
        audits,
        cloud_points: clouds,
        bounds: Some(bounds),
    })
}
