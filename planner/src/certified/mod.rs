//! Certified planning: answers that are proofs, or `undecided`.
//!
//! An adaptive quadtree over the world's bounds at the planning height, cells labelled
//! by [`crate::cells`]. Three answers:
//! * **found**: a path through FREE cells (consecutive ones share an edge or a
//!   corner), each segment checked to lie in the union of the path's FREE cells. Every point within [`SLACK`] of a FREE cell is safe (its
//!   queries were grown by `R + SLACK`), which absorbs the rounding of the check.
//! * **infeasible**: the cells reachable from the start through FREE ∪ MIXED cells
//!   (edge-adjacent) do not hold the goal. The cells tile the bounds, every point of a
//!   BLOCKED cell is unsafe, and where a continuous path crosses from cell to cell at a
//!   corner every cell around that point is unblocked, so they connect by edges: no
//!   continuous path (staying inside the bounds) exists.
//! * **undecided**: the budget (cells, minimum size, time) ran out first; the MIXED
//!   cells that stand in the way are reported.
//!
//! Refinement is where the search needs it: the MIXED cells on the best FREE ∪ MIXED
//! route, and when those are all at the minimum size, the MIXED cells of the component
//! reachable from the start.
//!
//! [`certify_swept`] proves any planner's path safe by covering the disk of radius `R`
//! swept along each segment with boxes on which every region answers Allowed.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::body::Body;
use crate::cells::{Blocker, CellLabel, Labeller, Rect};
use crate::geometry::{Aabb, Point};
use crate::region::Region;
use crate::statics::Statics;
use crate::status::{path_length, secs};

mod corridor;
mod quadtree;
mod route;
mod swept;

pub use corridor::{segment_covered, FreeSpace};
pub use swept::{certify_cells, certify_swept, SweptCertificate};

use corridor::path_through;
use quadtree::Tree;
use route::route;

/// Budgets and resolutions of the certified planner.
#[derive(Clone, Debug, Serialize)]
pub struct CertifiedConfig {
    /// Cells are not split below this side length (metres), except on the route where
    /// the decision is stuck (see [`CertifiedConfig::stuck_min_cell`]).
    pub min_cell: f64,
    /// When the best route is stuck on cells of `min_cell`, its MIXED cells (the
    /// narrowest part of the way: a door barely wider or narrower than the body) are
    /// split further, down to this side, before the rest of the component is refined.
    pub stuck_min_cell: f64,
    /// The most leaves the quadtree may have: cells are split while the leaves stay
    /// within it, then the answer is undecided.
    pub max_cells: usize,
    /// Stop (undecided) after this long: the clock is looked at between rounds and
    /// between batches of cells labelled, so a run ends within one batch of it.
    pub time_limit: Duration,
    /// Smallest box searched for when looking for a forbidden box that blocks a cell.
    pub probe_min: f64,
    /// Box queries per region per blocker search.
    pub probe_budget: usize,
    /// Box queries per region in the first, quick blocker search of a new cell (the
    /// full search comes when a route needs the cell, before it is split).
    pub quick_probe_budget: usize,
    /// Rounds of splitting the MIXED cells along a found corridor, for a shorter path.
    pub tighten_rounds: usize,
}

impl Default for CertifiedConfig {
    fn default() -> Self {
        CertifiedConfig {
            min_cell: 0.01,
            stuck_min_cell: 1e-4,
            max_cells: 200_000,
            time_limit: Duration::from_secs(30),
            probe_min: 1e-4,
            probe_budget: 150,
            quick_probe_budget: 8,
            tighten_rounds: 3,
        }
    }
}

/// The problem: where, with what body, against what.
pub struct CertifiedProblem<'r, 'a> {
    /// The world's bounds; only x and y are used (states stay inside them).
    pub bounds: Aabb,
    /// The height of the states (the sphere's centre).
    pub planning_height: f64,
    /// The robot's body.
    pub body: Body,
    /// Static shapes with exact distances, prepared for `body` at `planning_height`.
    pub statics: &'r Statics,
    /// Forbidden space that only answers point and box queries.
    pub regions: &'r mut [&'a mut dyn Region],
}

/// What a found path rests on.
#[derive(Clone, Debug, Serialize)]
pub struct PathProof {
    /// The FREE cells, in order, whose union holds every segment of the path.
    pub cells: Vec<Rect>,
}

/// What an infeasibility rests on.
#[derive(Clone, Debug, Serialize)]
pub struct InfeasibilityProof {
    /// Every FREE or MIXED cell reachable from the start; none holds the goal.
    pub reachable: Vec<(Rect, CellLabel)>,
    /// The BLOCKED cells bordering them, with what blocks each.
    pub wall: Vec<(Rect, Blocker)>,
}

/// How certified planning ended.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum CertifiedStatus {
    /// Proved: the path is safe.
    Found {
        /// Waypoints from start to goal (at the planning height).
        path: Vec<Point>,
        /// Length, metres.
        length: f64,
        /// The FREE cells it runs through.
        proof: PathProof,
    },
    /// Proved: no safe path inside the bounds exists.
    Infeasible {
        /// The separated component and its wall.
        proof: InfeasibilityProof,
    },
    /// Neither was proved within the budget.
    Undecided {
        /// Which budget stopped it.
        reason: String,
        /// The MIXED cells standing in the way (on the best remaining route).
        mixed_cells: Vec<Rect>,
        /// The smallest cell side reached.
        min_cell: f64,
    },
    /// Proved: the start state is unsafe (or outside the bounds).
    InvalidStart {
        /// Why.
        reason: String,
        /// What blocks it, when a blocker was found.
        blocker: Option<Blocker>,
    },
    /// Proved: the goal state is unsafe (or outside the bounds).
    InvalidGoal {
        /// Why.
        reason: String,
        /// What blocks it, when a blocker was found.
        blocker: Option<Blocker>,
    },
}

impl CertifiedStatus {
    /// `found`, `infeasible`, `undecided`, `invalid_start` or `invalid_goal`.
    pub fn name(&self) -> &'static str {
        match self {
            CertifiedStatus::Found { .. } => "found",
            CertifiedStatus::Infeasible { .. } => "infeasible",
            CertifiedStatus::Undecided { .. } => "undecided",
            CertifiedStatus::InvalidStart { .. } => "invalid_start",
            CertifiedStatus::InvalidGoal { .. } => "invalid_goal",
        }
    }
}

/// What certified planning cost.
#[derive(Clone, Debug, Default, Serialize)]
pub struct CertifiedStats {
    /// Leaves of the quadtree at the end.
    pub cells: usize,
    /// Of which FREE.
    pub free: usize,
    /// Of which BLOCKED.
    pub blocked: usize,
    /// Of which MIXED.
    pub mixed: usize,
    /// Box queries asked of the regions.
    pub box_queries: usize,
    /// Refinement rounds.
    pub rounds: usize,
    /// The smallest cell side.
    pub min_cell: f64,
    /// Wall-clock time.
    pub seconds: f64,
}

/// The outcome and its cost.
#[derive(Clone, Debug, Serialize)]
pub struct CertifiedResult {
    /// The answer.
    pub status: CertifiedStatus,
    /// What it cost.
    pub stats: CertifiedStats,
    /// Every cell at the end with its label (for pictures of the proof, and the FREE
    /// ones for planners that search inside them: [`CertifiedResult::free_cells`]).
    #[serde(skip)]
    pub cells: Vec<(Rect, CellLabel)>,
}

impl CertifiedResult {
    /// The FREE cells at the end (for [`FreeSpace`]).
    pub fn free_cells(&self) -> Vec<Rect> {
        self.cells
            .iter()
            .filter(|(_, label)| *label == CellLabel::Free)
            .map(|(rect, _)| *rect)
            .collect()
    }
}

/// Plans with proofs; see the module docs. `start` and `goal` are taken at their x, y.
///
/// Each round either decides (found, infeasible, undecided, or an endpoint proved
/// unsafe) or refines the cells in the way; [`Planning`] holds the phases.
pub fn plan_certified(
    problem: CertifiedProblem,
    start: Point,
    goal: Point,
    cfg: &CertifiedConfig,
) -> CertifiedResult {
    let t0 = Instant::now();
    debug_assert_eq!(problem.statics.body(), problem.body);
    let mut lab = Labeller::new(
        problem.regions,
        problem.statics,
        cfg.probe_min,
        cfg.probe_budget,
        cfg.quick_probe_budget,
    );
    let (s, g) = ((start.x, start.y), (goal.x, goal.y));
    if let Some(status) = endpoints_unsafe(&problem.bounds, s, g, &mut lab) {
        return finish(status, &lab, None, 0, t0);
    }
    let tree = Tree::initial(
        &problem.bounds,
        problem.body.radius(),
        cfg.min_cell,
        &mut lab,
    );
    let mut p = Planning {
        tree,
        lab,
        cfg,
        start: s,
        goal: g,
        height: problem.planning_height,
        t0,
    };
    let mut rounds = 0;
    let status = loop {
        rounds += 1;
        let (sl, gl) = (p.tree.leaves_at(s.0, s.1), p.tree.leaves_at(g.0, g.1));
        if let Some(status) = p.endpoint_blocked(&sl, &gl) {
            break status;
        }
        if let Some(found) = p.free_path(&sl, &gl) {
            break p.tightened(found, &sl, &gl);
        }
        let Some(best) = route(&p.tree, &sl, &gl, open, g, |m| p.mixed_weight(m), false) else {
            break p.infeasible(&sl);
        };
        match p.refinement(&best, &sl) {
            Refinement::Split(cells) => p.split_in_time(&cells),
            Refinement::Again => {}
            Refinement::Stuck { reason, in_the_way } => break p.undecided(reason, &in_the_way),
        }
    };
    finish(status, &p.lab, Some(&p.tree), rounds, t0)
}

/// The largest share of a route's length that counts as its narrow part
/// ([`Planning::narrow_part`]).
const NARROW_PART: f64 = 0.25;

/// Cells split or searched between looks at the clock.
const TIME_CHECK_CELLS: usize = 256;

/// FREE ∪ MIXED: the cells a continuous path may still cross.
fn open(c: CellLabel) -> bool {
    c != CellLabel::Blocked
}

/// The start or goal outside the bounds or within R of certainly forbidden space.
fn endpoints_unsafe(
    b: &Aabb,
    s: (f64, f64),
    g: (f64, f64),
    lab: &mut Labeller,
) -> Option<CertifiedStatus> {
    let inside =
        |p: (f64, f64)| b.min.x <= p.0 && p.0 <= b.max.x && b.min.y <= p.1 && p.1 <= b.max.y;
    if !inside(s) {
        return Some(CertifiedStatus::InvalidStart {
            reason: "the start is outside the bounds".into(),
            blocker: None,
        });
    }
    if !inside(g) {
        return Some(CertifiedStatus::InvalidGoal {
            reason: "the goal is outside the bounds".into(),
            blocker: None,
        });
    }
    if let Some(bl) = lab.point_blocker(s.0, s.1) {
        return Some(CertifiedStatus::InvalidStart {
            reason: "the start is within R of certainly forbidden space".into(),
            blocker: Some(bl),
        });
    }
    if let Some(bl) = lab.point_blocker(g.0, g.1) {
        return Some(CertifiedStatus::InvalidGoal {
            reason: "the goal is within R of certainly forbidden space".into(),
            blocker: Some(bl),
        });
    }
    None
}

/// The answer with its statistics and, when there are cells, the cells with their labels.
fn finish(
    status: CertifiedStatus,
    lab: &Labeller,
    tree: Option<&Tree>,
    rounds: usize,
    t0: Instant,
) -> CertifiedResult {
    let mut stats = CertifiedStats {
        box_queries: lab.box_queries,
        rounds,
        seconds: secs(t0.elapsed()),
        ..Default::default()
    };
    let mut cells = Vec::new();
    if let Some(t) = tree {
        stats.min_cell = f64::INFINITY;
        for l in t.live_leaves() {
            cells.push((l.rect, l.label));
            stats.cells += 1;
            stats.min_cell = stats.min_cell.min(l.rect.size());
            match l.label {
                CellLabel::Free => stats.free += 1,
                CellLabel::Blocked => stats.blocked += 1,
                CellLabel::Mixed => stats.mixed += 1,
            }
        }
    }
    let mut status = status;
    if let CertifiedStatus::Undecided { min_cell, .. } = &mut status {
        *min_cell = stats.min_cell;
    }
    CertifiedResult {
        status,
        stats,
        cells,
    }
}

/// A path proved safe: its length, waypoints, the leaves and their rectangles.
type ProvedPath = (f64, Vec<Point>, Vec<usize>, Vec<Rect>);

/// What a round that decided nothing does next.
enum Refinement {
    /// Split these MIXED leaves.
    Split(Vec<usize>),
    /// A blocker search changed labels: route again before splitting.
    Again,
    /// No budget or no size left: undecided, with the MIXED leaves in the way.
    Stuck {
        reason: String,
        in_the_way: Vec<usize>,
    },
}

/// The state of one certified planning run: the cells, their labeller, the budgets.
struct Planning<'c, 'r, 'a> {
    tree: Tree,
    lab: Labeller<'r, 'a>,
    cfg: &'c CertifiedConfig,
    start: (f64, f64),
    goal: (f64, f64),
    height: f64,
    t0: Instant,
}

impl Planning<'_, '_, '_> {
    /// A MIXED leaf that may still be split.
    fn splittable(&self, l: usize) -> bool {
        let leaf = &self.tree.leaves[l];
        leaf.label == CellLabel::Mixed && leaf.rect.size() / 2.0 >= self.cfg.min_cell
    }

    /// MIXED cells cost 4 times their length on the route that guides refinement.
    /// (Steering away from minimum-size ones as well was tried: it refines one route
    /// per round and is slower to conclude.)
    fn mixed_weight(&self, m: usize) -> f64 {
        if self.tree.leaves[m].label == CellLabel::Mixed {
            4.0
        } else {
            1.0
        }
    }

    /// Proved unsafe: the start or the goal lies in a BLOCKED leaf.
    fn endpoint_blocked(&self, sl: &[usize], gl: &[usize]) -> Option<CertifiedStatus> {
        let blocked = |ls: &[usize]| {
            ls.iter()
                .find(|&&l| self.tree.leaves[l].label == CellLabel::Blocked)
                .map(|&l| self.tree.leaves[l].blocker.as_deref().cloned())
        };
        if let Some(blocker) = blocked(sl) {
            return Some(CertifiedStatus::InvalidStart {
                reason: "the start lies in a blocked cell".into(),
                blocker,
            });
        }
        blocked(gl).map(|blocker| CertifiedStatus::InvalidGoal {
            reason: "the goal lies in a blocked cell".into(),
            blocker,
        })
    }

    /// A route through FREE leaves and a path through it that stays in their union.
    fn free_path(&self, sl: &[usize], gl: &[usize]) -> Option<ProvedPath> {
        let free = |c: CellLabel| c == CellLabel::Free;
        // Edges first: a path through cells that share edges is the common case, and
        // a corner step costs lookups; corners only when edges do not connect.
        let cells = route(&self.tree, sl, gl, free, self.goal, |_| 1.0, false)
            .or_else(|| route(&self.tree, sl, gl, free, self.goal, |_| 1.0, true))?;
        let rects: Vec<Rect> = cells.iter().map(|&l| self.tree.leaves[l].rect).collect();
        let p = path_through(&rects, self.start, self.goal)?;
        let path: Vec<Point> = p
            .iter()
            .map(|&(x, y)| Point::new(x, y, self.height))
            .collect();
        Some((path_length(&path), path, cells, rects))
    }

    /// Found, after tightening: the MIXED cells along the corridor are where the path
    /// keeps its margin; split them a few times and keep the shortest proved path.
    /// Only FREE cells matter now, so no blocker searches.
    fn tightened(&mut self, mut best: ProvedPath, sl: &[usize], gl: &[usize]) -> CertifiedStatus {
        self.lab.search_blockers = false;
        for _ in 0..self.cfg.tighten_rounds {
            let mut todo: Vec<usize> = best
                .2
                .iter()
                .flat_map(|&l| self.tree.neighbours_of(l).iter().copied())
                .filter(|&m| self.tree.alive(m) && self.splittable(m))
                .collect();
            todo.sort_unstable();
            todo.dedup();
            if todo.is_empty() || !self.room_for(todo.len()) || self.out_of_time() {
                break;
            }
            self.tree.split_all(&todo, &mut self.lab);
            // Only MIXED cells were split: the old corridor is still all leaves, and
            // so are the endpoints' leaves.
            if let Some(next) = self.free_path(sl, gl).filter(|n| n.0 < best.0) {
                best = next;
            }
        }
        let (length, path, _, rects) = best;
        CertifiedStatus::Found {
            path,
            length,
            proof: PathProof { cells: rects },
        }
    }

    /// Infeasible: the component reachable from the start through FREE ∪ MIXED leaves
    /// holds no goal leaf; the proof is that component and the BLOCKED leaves round it.
    fn infeasible(&self, sl: &[usize]) -> CertifiedStatus {
        let comp = self.tree.reachable(sl, open);
        let compset: HashSet<usize> = comp.iter().copied().collect();
        let mut wall = Vec::new();
        let mut wall_seen = HashSet::new();
        for &l in &comp {
            for &m in self.tree.neighbours_of(l) {
                if !compset.contains(&m) && wall_seen.insert(m) {
                    if let Some(bl) = self.tree.leaves[m].blocker.as_deref() {
                        wall.push((self.tree.leaves[m].rect, bl.clone()));
                    }
                }
            }
        }
        let reachable = comp
            .iter()
            .map(|&l| (self.tree.leaves[l].rect, self.tree.leaves[l].label))
            .collect();
        CertifiedStatus::Infeasible {
            proof: InfeasibilityProof { reachable, wall },
        }
    }

    /// What to refine on the best FREE ∪ MIXED route `best`. Its MIXED cells that had
    /// only the quick blocker search get the full one before any is split; one found
    /// blocked sends the next round round it. When the route is stuck on minimum-size
    /// cells, the component that separates or joins start and goal gets the full
    /// search of its cells (a blocked one may separate them); then the stuck cells are
    /// split further (to [`CertifiedConfig::stuck_min_cell`]) when they are a short
    /// stretch of the route, else the rest of the component is refined.
    fn refinement(&mut self, best: &[usize], sl: &[usize]) -> Refinement {
        if self.deepen_in_time(best) {
            return Refinement::Again;
        }
        let on_route: Vec<usize> = best
            .iter()
            .copied()
            .filter(|&l| self.tree.leaves[l].label == CellLabel::Mixed)
            .collect();
        let mut todo: Vec<usize> = on_route
            .iter()
            .copied()
            .filter(|&l| self.splittable(l))
            .collect();
        if todo.is_empty() {
            let component = self.tree.reachable(sl, open);
            if self.deepen_in_time(&component) {
                return Refinement::Again;
            }
            if self.narrow_part(best, &on_route) {
                // Stuck at the minimum size on a short stretch: its cells go finer.
                let floor = self.cfg.stuck_min_cell.min(self.cfg.min_cell);
                todo = on_route
                    .iter()
                    .copied()
                    .filter(|&l| self.tree.leaves[l].rect.size() / 2.0 >= floor)
                    .collect();
            }
            if todo.is_empty() {
                todo = component
                    .into_iter()
                    .filter(|&l| self.splittable(l))
                    .collect();
            }
        }
        let reason = if todo.is_empty() {
            format!(
                "every MIXED cell in the way is at the minimum size ({} m; {} m on the route)",
                self.cfg.min_cell, self.cfg.stuck_min_cell
            )
        } else if self.splits_left() == 0 {
            format!("the cell budget ({} cells) is spent", self.cfg.max_cells)
        } else if self.out_of_time() {
            format!("the time budget ({:?}) is spent", self.cfg.time_limit)
        } else {
            // As many as the cell budget holds, the route's first.
            todo.truncate(self.splits_left());
            return Refinement::Split(todo);
        };
        Refinement::Stuck {
            reason,
            in_the_way: on_route,
        }
    }

    /// Whether the MIXED cells of the route `best` are a short stretch of it (at most
    /// [`NARROW_PART`] of its length, by cell sides): a door or a gap, worth splitting
    /// below the minimum size. When most of the way is undecided, finer cells along
    /// all of it would only spend the budget.
    fn narrow_part(&self, best: &[usize], mixed: &[usize]) -> bool {
        let side =
            |ls: &[usize]| -> f64 { ls.iter().map(|&l| self.tree.leaves[l].rect.size()).sum() };
        side(mixed) <= NARROW_PART * side(best)
    }

    /// Undecided, with the MIXED cells in the way.
    fn undecided(&self, reason: String, in_the_way: &[usize]) -> CertifiedStatus {
        CertifiedStatus::Undecided {
            reason,
            mixed_cells: in_the_way
                .iter()
                .map(|&l| self.tree.leaves[l].rect)
                .collect(),
            min_cell: 0.0,
        }
    }

    /// Splitting `n` leaves (3 more leaves each) stays within the cell budget.
    fn room_for(&self, n: usize) -> bool {
        n <= self.splits_left()
    }

    /// How many leaves can still be split within the cell budget (counted in leaves).
    fn splits_left(&self) -> usize {
        self.cfg.max_cells.saturating_sub(self.tree.leaf_count()) / 3
    }

    fn out_of_time(&self) -> bool {
        self.t0.elapsed() > self.cfg.time_limit
    }

    /// Splits `cells` in batches, stopping between batches once the time is spent (a
    /// batch of box queries is where the time goes).
    fn split_in_time(&mut self, cells: &[usize]) {
        for batch in cells.chunks(TIME_CHECK_CELLS) {
            if self.out_of_time() {
                return;
            }
            self.tree.split_all(batch, &mut self.lab);
        }
    }

    /// [`Tree::deepen`] in batches while time is left. Did it block any cell?
    fn deepen_in_time(&mut self, cells: &[usize]) -> bool {
        let mut blocked = false;
        for batch in cells.chunks(TIME_CHECK_CELLS) {
            if self.out_of_time() {
                break;
            }
            blocked |= self.tree.deepen(&mut self.lab, batch);
        }
        blocked
    }
}
