//! A* on a lattice of robot positions: 8-connected in the plane of the start (or
//! 26-connected in 3D), no corner cutting, edges checked, optimal on the lattice, and a
//! proof (open list exhausted) when no lattice path exists.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::geometry::{Aabb, Point, Vector};
use crate::search::{astar, SearchOutcome, OCTILE_MOVES};
use crate::status::{check_endpoints, path_length, secs, Plan, PlanStatus, Stats};
use crate::validity::ClearanceChecker;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
/// How the lattice connects: in the start's plane or in 3D.
pub enum Connectivity {
    /// The plane z = start.z, 8 neighbours.
    Eight,
    /// 3D, 26 neighbours.
    TwentySix,
}

#[derive(Clone, Debug)]
/// A lattice search problem: where from, where to, at what resolution and within what.
pub struct GridProblem {
    /// Where the robot is; the lattice runs through it.
    pub start: Point,
    /// Where it should get to (within `goal_tolerance`).
    pub goal: Point,
    /// Reached when a lattice node is this close to the goal (keep it at least
    /// `resolution * sqrt(2) / 2` so that some node can be that close).
    pub goal_tolerance: f64,
    /// Lattice spacing, metres.
    pub resolution: f64,
    /// Where the lattice may go (z is ignored for [`Connectivity::Eight`]).
    pub bounds: Aabb,
    /// 2D (8 neighbours) or 3D (26).
    pub connectivity: Connectivity,
    /// Give up with [`PlanStatus::Timeout`] after this long (`None`: never).
    pub time_budget: Option<Duration>,
}

/// The most an octile distance exceeds the Euclidean one, sqrt(4 - 2 sqrt 2): used to
/// keep the goal-tolerance heuristic admissible.
const OCTILE_OVER_EUCLID: f64 = 1.082_392_200_292_394;

struct Lattice {
    origin: Point,
    res: f64,
    lo: [i64; 3],
    dims: [usize; 3],
}

impl Lattice {
    fn id(&self, c: [i64; 3]) -> Option<usize> {
        let mut id = 0usize;
        for a in (0..3).rev() {
            let k = c[a] - self.lo[a];
            if k < 0 || k as usize >= self.dims[a] {
                return None;
            }
            id = id * self.dims[a] + k as usize;
        }
        Some(id)
    }
    fn cell(&self, id: usize) -> [i64; 3] {
        let x = id % self.dims[0];
        let y = (id / self.dims[0]) % self.dims[1];
        let z = id / (self.dims[0] * self.dims[1]);
        [
            x as i64 + self.lo[0],
            y as i64 + self.lo[1],
            z as i64 + self.lo[2],
        ]
    }
    fn point(&self, c: [i64; 3]) -> Point {
        self.origin + Vector::new(c[0] as f64, c[1] as f64, c[2] as f64) * self.res
    }
    fn len(&self) -> usize {
        self.dims.iter().product()
    }
}

/// Plans on the lattice through the start. See the module docs for the guarantees.
///
/// Contract: the path's nodes and every edge between them passed the checker (nodes
/// once each, cached; edge interiors sampled at its edge step), so the path keeps the
/// checker's guarantees. It is the shortest lattice path (within
/// [`crate::search::F_QUANTUM`]). [`PlanStatus::Infeasible`] is a proof that no lattice
/// path exists at this resolution; an invalid start or goal is refused with the name of
/// the obstacle.
///
/// ```
/// use stpr_planner::astar::{plan, Connectivity, GridProblem};
/// use stpr_planner::geometry::{pose_xyz_rpy, Aabb, Point, Vector};
/// use stpr_planner::shape::Shape;
/// use stpr_planner::validity::ClearanceChecker;
///
/// let room = Aabb::from_bounds([0.0, 4.0, 0.0, 4.0, 0.0, 1.0]);
/// let mut checker = ClearanceChecker::new(0.2, 0.05).with_bounds(room);
/// // A wall across the room, 1 m short of its top edge.
/// checker.add_shape("wall", Shape::Box {
///     pose: pose_xyz_rpy(2.0, 1.5, 0.5, 0.0, 0.0, 0.0),
///     size: Vector::new(0.1, 3.0, 1.0),
/// });
/// let mut problem = GridProblem {
///     start: Point::new(1.0, 1.0, 0.1),
///     goal: Point::new(3.0, 1.0, 0.1),
///     goal_tolerance: 0.05,
///     resolution: 0.05,
///     bounds: room,
///     connectivity: Connectivity::Eight,
///     time_budget: None,
/// };
/// let found = plan(&problem, &checker);
/// assert!(found.plan().unwrap().length > 4.0, "it goes round the wall's end");
/// // Close the gap: now there is provably no way through.
/// checker.add_shape("door", Shape::Box {
///     pose: pose_xyz_rpy(2.0, 3.5, 0.5, 0.0, 0.0, 0.0),
///     size: Vector::new(0.1, 1.0, 1.0),
/// });
/// assert_eq!(plan(&problem, &checker).name(), "infeasible");
/// problem.start = Point::new(2.1, 1.0, 0.1);
/// assert_eq!(plan(&problem, &checker).name(), "invalid_start");
/// ```
pub fn plan(problem: &GridProblem, checker: &ClearanceChecker) -> PlanStatus {
    let started = Instant::now();
    if let Some(refused) = check_endpoints(checker, &problem.start, &problem.goal) {
        return refused;
    }
    let res = problem.resolution;
    let b = &problem.bounds;
    let s = problem.start;
    let axis = |lo: f64, hi: f64, o: f64| -> (i64, usize) {
        let a = ((lo - o) / res).floor() as i64;
        let z = ((hi - o) / res).ceil() as i64;
        (a.min(0), (z.max(0) - a.min(0) + 1) as usize)
    };
    let (lx, nx) = axis(b.min.x, b.max.x, s.x);
    let (ly, ny) = axis(b.min.y, b.max.y, s.y);
    let (lz, nz) = match problem.connectivity {
        Connectivity::Eight => (0, 1),
        Connectivity::TwentySix => axis(b.min.z, b.max.z, s.z),
    };
    let lat = Lattice {
        origin: s,
        res,
        lo: [lx, ly, lz],
        dims: [nx, ny, nz],
    };
    let n = lat.len();
    let start_id = lat.id([0, 0, 0]).expect("the start is on its own lattice");

    // Node validity, computed once per node: 0 unknown, 1 free, 2 blocked.
    let valid = std::cell::RefCell::new(vec![0u8; n]);
    let is_free = |id: usize| -> bool {
        let mut v = valid.borrow_mut();
        if v[id] == 0 {
            v[id] = if checker.is_valid(&lat.point(lat.cell(id))) {
                1
            } else {
                2
            };
        }
        v[id] == 1
    };
    let offsets: Vec<[i64; 3]> = match problem.connectivity {
        Connectivity::Eight => OCTILE_MOVES.iter().map(|&(x, y)| [x, y, 0]).collect(),
        Connectivity::TwentySix => {
            let mut v = Vec::new();
            for x in -1..=1 {
                for y in -1..=1 {
                    for z in -1..=1 {
                        if (x, y, z) != (0, 0, 0) {
                            v.push([x, y, z]);
                        }
                    }
                }
            }
            v
        }
    };
    let successors = |id: usize, out: &mut Vec<(usize, f64)>| {
        let c = lat.cell(id);
        let here = lat.point(c);
        'next: for o in &offsets {
            let nc = [c[0] + o[0], c[1] + o[1], c[2] + o[2]];
            let Some(nid) = lat.id(nc) else { continue };
            if !is_free(nid) {
                continue;
            }
            // No corner cutting: every move made of a subset of this move's
            // components must be free too.
            let nonzero: Vec<usize> = (0..3).filter(|&a| o[a] != 0).collect();
            if nonzero.len() > 1 {
                for mask in 1..(1 << nonzero.len()) - 1 {
                    let mut sc = c;
                    for (bit, &a) in nonzero.iter().enumerate() {
                        if mask & (1 << bit) != 0 {
                            sc[a] += o[a];
                        }
                    }
                    match lat.id(sc) {
                        Some(sid) if is_free(sid) => {}
                        _ => continue 'next,
                    }
                }
            }
            let there = lat.point(nc);
            // Both ends are known free (the cache above); only the interior is left.
            if !checker.edge_interior_valid(&here, &there) {
                continue;
            }
            out.push((nid, res * (nonzero.len() as f64).sqrt()));
        }
    };
    let goal = problem.goal;
    let tol = problem.goal_tolerance;
    let heuristic = |id: usize| {
        let p = lat.point(lat.cell(id));
        let mut d = [
            (p.x - goal.x).abs(),
            (p.y - goal.y).abs(),
            (p.z - goal.z).abs(),
        ];
        d.sort_by(|a, b| b.total_cmp(a));
        let octile = d[0] + (2f64.sqrt() - 1.0) * d[1] + (3f64.sqrt() - 2f64.sqrt()) * d[2];
        (octile - OCTILE_OVER_EUCLID * tol).max(0.0)
    };
    let success = |id: usize| (lat.point(lat.cell(id)) - goal).norm() <= tol;
    let deadline = problem.time_budget.map(|t| started + t);
    let outcome = astar(n, &[start_id], successors, heuristic, success, deadline);
    let stats = |expanded: usize, generated: usize| Stats {
        expansions: expanded,
        nodes: generated,
        seconds: secs(started.elapsed()),
        stopped_by: None,
    };
    match outcome {
        SearchOutcome::Found {
            path,
            expanded,
            generated,
            ..
        } => {
            let mut pts: Vec<Point> = path.iter().map(|&id| lat.point(lat.cell(id))).collect();
            let last = *pts.last().unwrap();
            if last != goal && checker.edge_valid(&last, &goal) {
                pts.push(goal);
            }
            Plan {
                length: path_length(&pts),
                path: pts,
                stats: stats(expanded, generated),
            }
            .into()
        }
        SearchOutcome::Exhausted {
            expanded,
            generated,
        } => PlanStatus::Infeasible {
            stats: stats(expanded, generated),
        },
        SearchOutcome::OutOfTime {
            expanded,
            generated,
        } => PlanStatus::Timeout {
            stats: stats(expanded, generated),
        },
    }
}

impl From<Plan> for PlanStatus {
    fn from(p: Plan) -> Self {
        PlanStatus::Found(p)
    }
}
