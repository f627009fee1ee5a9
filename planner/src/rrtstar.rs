//! RRT* (Karaman & Frazzoli 2011) in continuous 2D or 3D: seedable, with a step size,
//! goal bias, the theory's shrinking rewiring radius, iteration and time budgets, and
//! every edge checked. It returns the best path found, or "no path within budget": a
//! sampling planner cannot prove that no path exists.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use rand::Rng;

use crate::geometry::{Aabb, Point, Vector};
use crate::sampling::rng;
use crate::status::{check_endpoints, path_length, secs, Plan, PlanStatus, Stats};
use crate::validity::ClearanceChecker;

#[derive(Clone, Debug)]
/// RRT* settings; [`Default`] gives OMPL-like values.
pub struct RrtStarConfig {
    /// Longest edge the tree grows by (the theory's eta).
    pub step: f64,
    /// Probability of sampling the goal.
    pub goal_bias: f64,
    /// Stop after this many iterations ([`PlanStatus::NoPathWithinBudget`] if none found).
    pub max_iterations: usize,
    /// Stop after this long ([`PlanStatus::Timeout`] if none found).
    pub time_budget: Option<Duration>,
    /// Stop once a path is found and its cost has stopped improving: see
    /// [`Convergence`]. `None` runs the whole iteration budget.
    pub convergence: Option<Convergence>,
    /// Seed of the sampler: same seed, same tree.
    pub seed: u64,
    /// Multiplies the theory's minimum gamma (OMPL's default is 1.1).
    pub rewire_factor: f64,
    /// 2 plans in the plane z = start.z; 3 in the bounds' full box.
    pub dims: usize,
}

/// RRT*'s stopping rule: the best path's cost has improved by less than `relative` (a
/// fraction of it) over the last `window` iterations. The cost is looked at every
/// [`CONVERGENCE_STRIDE`] iterations.
#[derive(Clone, Copy, Debug)]
pub struct Convergence {
    /// Iterations without enough improvement before stopping.
    pub window: usize,
    /// The improvement that counts, as a fraction of the best cost.
    pub relative: f64,
}

impl Default for Convergence {
    fn default() -> Self {
        Convergence {
            window: 5_000,
            relative: 0.001,
        }
    }
}

/// Iterations between looks at the best cost (and at the clock).
pub const CONVERGENCE_STRIDE: usize = 256;

impl Default for RrtStarConfig {
    fn default() -> Self {
        RrtStarConfig {
            step: 0.5,
            goal_bias: 0.05,
            max_iterations: 20_000,
            time_budget: None,
            convergence: Some(Convergence::default()),
            seed: 0,
            rewire_factor: 1.1,
            dims: 2,
        }
    }
}

#[derive(Clone, Debug)]
/// A continuous planning problem.
pub struct RrtProblem {
    /// Where the robot is.
    pub start: Point,
    /// Where it should get to.
    pub goal: Point,
    /// Reached when a tree node is this close to the goal.
    pub goal_tolerance: f64,
    /// The sampling space.
    pub bounds: Aabb,
}

/// Buckets for nearest and near queries on a growing point set.
struct Buckets {
    cell: f64,
    map: HashMap<(i64, i64, i64), Vec<u32>>,
    /// 2D: every point has the same z, so only one layer of cells is searched.
    flat: bool,
}

impl Buckets {
    fn key(&self, p: &Point) -> (i64, i64, i64) {
        (
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
            (p.z / self.cell).floor() as i64,
        )
    }
    fn insert(&mut self, p: &Point, id: u32) {
        let k = self.key(p);
        self.map.entry(k).or_default().push(id);
    }
    fn within(&self, nodes: &[Point], p: &Point, r: f64, out: &mut Vec<u32>) {
        out.clear();
        let reach = (r / self.cell).ceil() as i64;
        let (x, y, z) = self.key(p);
        let zr = if self.flat { 0 } else { reach };
        for dx in -reach..=reach {
            for dy in -reach..=reach {
                for dz in -zr..=zr {
                    if let Some(v) = self.map.get(&(x + dx, y + dy, z + dz)) {
                        out.extend(v.iter().filter(|&&i| (nodes[i as usize] - p).norm() <= r));
                    }
                }
            }
        }
    }
    fn nearest(&self, nodes: &[Point], p: &Point) -> u32 {
        let (x, y, z) = self.key(p);
        let mut best = (f64::INFINITY, 0u32);
        let mut ring = 0i64;
        loop {
            let zr = if self.flat { 0 } else { ring };
            for dx in -ring..=ring {
                for dy in -ring..=ring {
                    for dz in -zr..=zr {
                        if dx.abs().max(dy.abs()).max(dz.abs()) != ring {
                            continue;
                        }
                        if let Some(v) = self.map.get(&(x + dx, y + dy, z + dz)) {
                            for &i in v {
                                let d = (nodes[i as usize] - p).norm_squared();
                                if d < best.0 {
                                    best = (d, i);
                                }
                            }
                        }
                    }
                }
            }
            if best.0.sqrt() <= ring as f64 * self.cell || ring > 1 << 12 {
                return best.1;
            }
            ring += 1;
        }
    }
}

/// Grows an RRT* tree from the start until the iteration or time budget ends, and
/// returns the cheapest path to the goal region it found.
///
/// Contract: every edge of the returned path passed [`ClearanceChecker::edge_valid`], so
/// the path keeps the checker's guarantees; an invalid start or goal is refused before
/// any sampling; "no path" is [`PlanStatus::NoPathWithinBudget`] (or `Timeout`), never
/// a proof that none exists. The same seed gives the same path.
///
/// ```
/// use stpr_planner::geometry::{pose_xyz_rpy, Aabb, Point, Vector};
/// use stpr_planner::rrtstar::{plan, RrtProblem, RrtStarConfig};
/// use stpr_planner::shape::Shape;
/// use stpr_planner::validity::ClearanceChecker;
///
/// let room = Aabb::from_bounds([0.0, 4.0, 0.0, 4.0, 0.0, 0.0]);
/// let mut checker = ClearanceChecker::new(0.1, 0.05).with_bounds(room.inflate(0.5));
/// // A pillar between start and goal.
/// checker.add_shape("pillar", Shape::Box {
///     pose: pose_xyz_rpy(2.0, 2.0, 0.0, 0.0, 0.0, 0.0),
///     size: Vector::new(1.0, 1.0, 1.0),
/// });
/// let problem = RrtProblem {
///     start: Point::new(0.5, 2.0, 0.0),
///     goal: Point::new(3.5, 2.0, 0.0),
///     goal_tolerance: 0.1,
///     bounds: room,
/// };
/// let cfg = RrtStarConfig { max_iterations: 3000, seed: 1, ..Default::default() };
/// let path = plan(&problem, &cfg, &checker).plan().unwrap().clone();
/// // Around the pillar, so longer than the straight 3 m.
/// assert!(path.length > 3.2);
/// assert!(path.path.windows(2).all(|e| checker.edge_valid(&e[0], &e[1])));
/// ```
pub fn plan(problem: &RrtProblem, cfg: &RrtStarConfig, checker: &ClearanceChecker) -> PlanStatus {
    if let Some(refused) = check_endpoints(checker, &problem.start, &problem.goal) {
        return refused;
    }
    plan_in(problem, cfg, checker)
}

/// What RRT* asks of the space it grows in.
pub trait EdgeValidity {
    /// Is the straight edge from `a` (a valid state) to `b` valid, `b` included?
    fn edge_valid(&self, a: &Point, b: &Point) -> bool;
}

impl EdgeValidity for ClearanceChecker {
    fn edge_valid(&self, a: &Point, b: &Point) -> bool {
        ClearanceChecker::edge_valid(self, a, b)
    }
}

/// RRT* in any space that checks edges (the start must be valid; the goal is only
/// reached through valid edges). [`plan`] is this with the endpoints checked first.
pub fn plan_in(
    problem: &RrtProblem,
    cfg: &RrtStarConfig,
    checker: &impl EdgeValidity,
) -> PlanStatus {
    let started = Instant::now();
    let d = cfg.dims.clamp(2, 3);
    let b = problem.bounds;
    let z0 = problem.start.z;
    // gamma* = 2 (1 + 1/d)^(1/d) (mu(X_free) / zeta_d)^(1/d); the free volume is taken
    // as the bounds' (an over-estimate keeps the radius above the theory's minimum).
    let (measure, zeta) = if d == 2 {
        (b.size().x * b.size().y, std::f64::consts::PI)
    } else {
        (b.volume(), 4.0 / 3.0 * std::f64::consts::PI)
    };
    let df = d as f64;
    let gamma =
        cfg.rewire_factor * 2.0 * (1.0 + 1.0 / df).powf(1.0 / df) * (measure / zeta).powf(1.0 / df);

    let mut r = rng(cfg.seed);
    let mut nodes: Vec<Point> = vec![problem.start];
    let mut parent: Vec<u32> = vec![u32::MAX];
    let mut cost: Vec<f64> = vec![0.0];
    let mut children: Vec<Vec<u32>> = vec![Vec::new()];
    let mut buckets = Buckets {
        cell: cfg.step.max(1e-6),
        map: HashMap::new(),
        flat: d == 2,
    };
    buckets.insert(&problem.start, 0);
    let mut goal_nodes: Vec<u32> = Vec::new();
    let mut near = Vec::new();
    let mut iterations = 0;
    let mut stopped_by = "iteration_budget";
    // (best cost when it last improved enough, at which iteration)
    let mut last_gain = (f64::INFINITY, 0usize);

    while iterations < cfg.max_iterations {
        iterations += 1;
        if iterations % CONVERGENCE_STRIDE == 0 {
            if cfg.time_budget.is_some_and(|t| started.elapsed() >= t) {
                stopped_by = "time_budget";
                break;
            }
            if let Some(rule) = cfg.convergence {
                let best = goal_nodes
                    .iter()
                    .map(|&g| cost[g as usize])
                    .fold(f64::INFINITY, f64::min);
                if best < last_gain.0 * (1.0 - rule.relative) {
                    last_gain = (best, iterations);
                } else if best.is_finite() && iterations - last_gain.1 >= rule.window {
                    stopped_by = "cost_converged";
                    break;
                }
            }
        }
        let target = if r.random::<f64>() < cfg.goal_bias {
            problem.goal
        } else {
            let z = if d == 2 {
                z0
            } else {
                r.random_range(b.min.z..=b.max.z)
            };
            Point::new(
                r.random_range(b.min.x..=b.max.x),
                r.random_range(b.min.y..=b.max.y),
                z,
            )
        };
        let nearest = buckets.nearest(&nodes, &target) as usize;
        let from = nodes[nearest];
        let dir: Vector = target - from;
        let len = dir.norm();
        if len < 1e-12 {
            continue;
        }
        let new = if len > cfg.step {
            from + dir * (cfg.step / len)
        } else {
            target
        };
        if !checker.edge_valid(&from, &new) {
            continue;
        }
        let n = nodes.len() as f64 + 1.0;
        let radius = (gamma * (n.ln() / n).powf(1.0 / df)).min(cfg.step);
        buckets.within(&nodes, &new, radius, &mut near);
        // Choose the parent: cheapest first, collision-check lazily.
        let mut candidates: Vec<(f64, u32)> = near
            .iter()
            .map(|&i| (cost[i as usize] + (nodes[i as usize] - new).norm(), i))
            .collect();
        candidates.push((cost[nearest] + (from - new).norm(), nearest as u32));
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        let Some(&(new_cost, p)) = candidates
            .iter()
            .find(|(_, i)| *i as usize == nearest || checker.edge_valid(&nodes[*i as usize], &new))
        else {
            continue;
        };
        let id = nodes.len() as u32;
        nodes.push(new);
        parent.push(p);
        cost.push(new_cost);
        children.push(Vec::new());
        children[p as usize].push(id);
        buckets.insert(&new, id);
        if (new - problem.goal).norm() <= problem.goal_tolerance {
            goal_nodes.push(id);
        }
        // Rewire the neighbours through the new node where that is cheaper.
        for &i in &near {
            let i = i as usize;
            if i as u32 == p {
                continue;
            }
            let via = new_cost + (nodes[i] - new).norm();
            if via + 1e-12 < cost[i] && checker.edge_valid(&new, &nodes[i]) {
                let old = parent[i] as usize;
                children[old].retain(|&c| c as usize != i);
                parent[i] = id;
                children[id as usize].push(i as u32);
                let delta = cost[i] - via;
                let mut stack = vec![i as u32];
                while let Some(c) = stack.pop() {
                    cost[c as usize] -= delta;
                    stack.extend(children[c as usize].iter().copied());
                }
            }
        }
    }

    let stats = Stats {
        expansions: iterations,
        nodes: nodes.len(),
        seconds: secs(started.elapsed()),
        stopped_by: Some(stopped_by),
    };
    // The best goal node, counting the last hop to the exact goal when it is free.
    let best = goal_nodes
        .iter()
        .map(|&g| {
            let g = g as usize;
            let hop = (problem.goal - nodes[g]).norm();
            let exact = hop > 0.0 && checker.edge_valid(&nodes[g], &problem.goal);
            (cost[g] + if exact { hop } else { 0.0 }, g, exact)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0));
    match best {
        Some((_, g, exact)) => {
            let mut path = vec![nodes[g]];
            let mut cur = g;
            while parent[cur] != u32::MAX {
                cur = parent[cur] as usize;
                path.push(nodes[cur]);
            }
            path.reverse();
            if exact {
                path.push(problem.goal);
            }
            PlanStatus::Found(Plan {
                length: path_length(&path),
                path,
                stats,
            })
        }
        None if stopped_by == "time_budget" => PlanStatus::Timeout { stats },
        None => PlanStatus::NoPathWithinBudget { stats },
    }
}
