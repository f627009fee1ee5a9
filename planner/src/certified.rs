//! Certified planning: answers that are proofs, or `undecided`.
//!
//! An adaptive quadtree over the world's bounds at the planning height, cells labelled
//! by [`crate::cells`]. Three answers:
//! * **found**: a path through FREE cells, each segment checked to lie in the union of
//!   the path's FREE cells. Every point within [`SLACK`] of a FREE cell is safe (its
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

use std::cell::OnceCell;
use std::collections::{BinaryHeap, HashMap, HashSet};

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::body::Body;
use crate::cells::{dist, Blocker, CellLabel, Labeller, Rect, SLACK};
use crate::geometry::{Aabb, Point};
use crate::region::{BoxVerdict, Region};
use crate::statics::Statics;
use crate::status::{path_length, secs};

/// Initial cells per side of the blocks asked first (see [`plan_certified`]).
const BLOCK: usize = 8;

/// Budgets and resolutions of the certified planner.
#[derive(Clone, Debug, Serialize)]
pub struct CertifiedConfig {
    /// Cells are not split below this side length (metres).
    pub min_cell: f64,
    /// Stop (undecided) when the quadtree has this many leaves.
    pub max_cells: usize,
    /// Stop (undecided) after this long.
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
    /// Every FREE cell at the end (for planners that search inside them: [`FreeSpace`]).
    #[serde(skip)]
    pub free_cells: Vec<Rect>,
}

/// The union of FREE cells as a space to plan in: an edge is valid when it lies in the
/// union ([`segment_covered`]), so every state on it is proved safe.
pub struct FreeSpace {
    cells: Vec<Rect>,
    bucket: f64,
    buckets: HashMap<(i64, i64), Vec<usize>>,
}

impl FreeSpace {
    /// Indexes `cells` in square buckets of side `bucket`.
    pub fn new(cells: Vec<Rect>, bucket: f64) -> FreeSpace {
        let bucket = bucket.max(1e-6);
        let mut buckets: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (i, c) in cells.iter().enumerate() {
            let k = |v: f64| (v / bucket).floor() as i64;
            for x in k(c.x0)..=k(c.x1) {
                for y in k(c.y0)..=k(c.y1) {
                    buckets.entry((x, y)).or_default().push(i);
                }
            }
        }
        FreeSpace {
            cells,
            bucket,
            buckets,
        }
    }

    /// The cells that meet the segment's bounding box.
    fn near(&self, a: (f64, f64), b: (f64, f64)) -> Vec<Rect> {
        let k = |v: f64| (v / self.bucket).floor() as i64;
        let mut ids: Vec<usize> = Vec::new();
        for x in k(a.0.min(b.0))..=k(a.0.max(b.0)) {
            for y in k(a.1.min(b.1))..=k(a.1.max(b.1)) {
                if let Some(v) = self.buckets.get(&(x, y)) {
                    ids.extend(v);
                }
            }
        }
        ids.sort_unstable();
        ids.dedup();
        let (x0, x1, y0, y1) = (a.0.min(b.0), a.0.max(b.0), a.1.min(b.1), a.1.max(b.1));
        ids.into_iter()
            .map(|i| self.cells[i])
            .filter(|c| c.x0 <= x1 && x0 <= c.x1 && c.y0 <= y1 && y0 <= c.y1)
            .collect()
    }

    /// The cells that meet some segment of `path` (the ones its certificate needs).
    pub fn cells_along(&self, path: &[Point]) -> Vec<Rect> {
        let mut out: Vec<Rect> = Vec::new();
        for w in path.windows(2) {
            for c in self.near((w[0].x, w[0].y), (w[1].x, w[1].y)) {
                let meets = clip((w[0].x, w[0].y), (w[1].x, w[1].y), &c).is_some();
                if meets && !out.contains(&c) {
                    out.push(c);
                }
            }
        }
        out
    }
}

/// The parameter span `[t0, t1]` of the segment `a + t (b - a)`, `t` in `[0, 1]`,
/// inside the closed rectangle (Liang–Barsky), if any.
fn clip(a: (f64, f64), b: (f64, f64), c: &Rect) -> Option<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - c.x0),
        (dx, c.x1 - a.0),
        (-dy, a.1 - c.y0),
        (dy, c.y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

impl crate::rrtstar::EdgeValidity for FreeSpace {
    fn edge_valid(&self, a: &Point, b: &Point) -> bool {
        let (p, q) = ((a.x, a.y), (b.x, b.y));
        segment_covered(p, q, &self.near(p, q))
    }
}

struct Leaf {
    rect: Rect,
    label: CellLabel,
    /// Regions (bit k) that allow this cell's whole neighbourhood: its children's too.
    allowed: u64,
    blocker: Option<Box<Blocker>>,
    /// Had the full blocker search, or needs none (not MIXED).
    searched: bool,
    /// Index of its first child once split (the four are consecutive); `NONE` while a leaf.
    kids: usize,
}

const NONE: usize = usize::MAX;

impl Leaf {
    /// Not split (yet).
    fn is_leaf(&self) -> bool {
        self.kids == NONE
    }

    /// A new leaf with what [`Labeller::label`] said of it.
    fn new(rect: Rect, labelled: (CellLabel, Option<Blocker>, u64), lab: &Labeller) -> Leaf {
        let (label, blocker, allowed) = labelled;
        Leaf {
            rect,
            label,
            allowed,
            searched: label != CellLabel::Mixed || lab.searches_fully(),
            blocker: blocker.map(Box::new),
            kids: NONE,
        }
    }
}

/// The cells as a forest of quadtrees, one per cell of the initial grid: leaf `k < nx *
/// ny` is the root of initial cell `k`, and a split cell keeps its place with its four
/// children appended. Split midpoints are computed once, so cells that share an edge
/// share its coordinate bit for bit, and neighbours are found by descending the trees
/// next to an edge (no hashing). A leaf's neighbours are found when first asked and
/// kept until a neighbour splits: A* runs several times over mostly the same leaves.
struct Tree {
    leaves: Vec<Leaf>,
    /// Per leaf, its neighbours once asked for ([`Tree::neighbours_of`]).
    around: Vec<OnceCell<Box<[usize]>>>,
    nx: usize,
    ny: usize,
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Tree {
    /// The roots: the cells of the grid on `xs` x `ys` ([`grid_cells`]) as labelled.
    fn new(
        xs: Vec<f64>,
        ys: Vec<f64>,
        cells: Vec<Rect>,
        labels: Vec<(CellLabel, Option<Blocker>, u64)>,
        lab: &Labeller,
    ) -> Tree {
        let mut tree = Tree {
            leaves: Vec::new(),
            around: Vec::new(),
            nx: xs.len() - 1,
            ny: ys.len() - 1,
            x: xs,
            y: ys,
        };
        for (rect, labelled) in cells.into_iter().zip(labels) {
            tree.push(Leaf::new(rect, labelled, lab));
        }
        tree
    }

    fn alive(&self, l: usize) -> bool {
        self.leaves[l].is_leaf()
    }

    fn home_of(&self, px: f64, py: f64) -> Vec<usize> {
        // The initial cells whose closed rectangle holds the point (1, 2 or 4).
        let find = |v: &[f64], p: f64| -> Vec<usize> {
            let n = v.len() - 1;
            (0..n).filter(|&i| v[i] <= p && p <= v[i + 1]).collect()
        };
        let (ix, iy) = (find(&self.x, px), find(&self.y, py));
        let mut out = Vec::new();
        for &i in &ix {
            for &j in &iy {
                out.push(j * self.nx + i);
            }
        }
        out
    }

    fn leaves_at(&self, px: f64, py: f64) -> Vec<usize> {
        let mut out = Vec::new();
        let mut stack = self.home_of(px, py);
        while let Some(l) = stack.pop() {
            if !self.leaves[l].rect.contains(px, py) {
                continue;
            }
            match self.leaves[l].kids {
                NONE => out.push(l),
                k => stack.extend(k..k + 4),
            }
        }
        out.sort_unstable();
        out
    }

    /// Leaves sharing an edge segment of positive length with leaf `l`, in creation
    /// order (the order A* breaks ties in; it matters for its speed).
    fn find_neighbours(&self, l: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let a = self.leaves[l].rect;
        let h = l_home(self, a);
        let (hx, hy) = (h % self.nx, h / self.nx);
        // (axis of the edge's coordinate, the coordinate, neighbours lie above it?, the
        // initial cell across when the edge is on its home's border)
        let sides = [
            (
                0,
                a.x0,
                false,
                (a.x0 == self.x[hx] && hx > 0).then(|| h - 1),
            ),
            (
                0,
                a.x1,
                true,
                (a.x1 == self.x[hx + 1] && hx + 1 < self.nx).then(|| h + 1),
            ),
            (
                1,
                a.y0,
                false,
                (a.y0 == self.y[hy] && hy > 0).then(|| h - self.nx),
            ),
            (
                1,
                a.y1,
                true,
                (a.y1 == self.y[hy + 1] && hy + 1 < self.ny).then(|| h + self.nx),
            ),
        ];
        let mut stack = Vec::new();
        for (axis, v, above, across) in sides {
            stack.clear();
            stack.push(across.unwrap_or(h));
            while let Some(m) = stack.pop() {
                let b = self.leaves[m].rect;
                let (lo, hi, olo, ohi, alo, ahi) = if axis == 0 {
                    (b.x0, b.x1, b.y0, b.y1, a.y0, a.y1)
                } else {
                    (b.y0, b.y1, b.x0, b.x1, a.x0, a.x1)
                };
                // Reaches the edge from the right side, with positive overlap along it.
                let touches = if above {
                    lo <= v && v < hi
                } else {
                    lo < v && v <= hi
                };
                if !touches || alo.max(olo) >= ahi.min(ohi) {
                    continue;
                }
                match self.leaves[m].kids {
                    NONE => {
                        // A leaf reaching across the edge would overlap `a`: the edge
                        // is its side.
                        if m != l && (if above { lo == v } else { hi == v }) {
                            out.push(m);
                        }
                    }
                    k => stack.extend(k..k + 4),
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// The neighbours of leaf `l` ([`Tree::find_neighbours`]), kept.
    fn neighbours_of(&self, l: usize) -> &[usize] {
        self.around[l].get_or_init(|| self.find_neighbours(l).into_boxed_slice())
    }

    fn push(&mut self, leaf: Leaf) {
        self.leaves.push(leaf);
        self.around.push(OnceCell::new());
    }

    /// Splits each leaf of `ls` into its quadrants, labelling all of them in one batch.
    fn split_all(&mut self, ls: &[usize], lab: &mut Labeller) {
        let mut kids = Vec::with_capacity(4 * ls.len());
        let mut masks = Vec::with_capacity(4 * ls.len());
        for &l in ls {
            for k in self.leaves[l].rect.split4() {
                kids.push(k);
                masks.push(self.leaves[l].allowed);
            }
        }
        let labels = lab.label(&kids, &masks);
        // The leaves next to a split one get new neighbours. (The split leaf's own list
        // is dead once it is split: taken, not copied.)
        for &l in ls {
            let around = match self.around[l].take() {
                Some(kept) => kept,
                None => self.find_neighbours(l).into_boxed_slice(),
            };
            for &m in around.iter() {
                self.around[m].take();
            }
        }
        let base = self.leaves.len();
        for (i, &l) in ls.iter().enumerate() {
            self.leaves[l].kids = base + 4 * i;
        }
        for (rect, labelled) in kids.into_iter().zip(labels) {
            self.push(Leaf::new(rect, labelled, lab));
        }
    }
}

/// The cells of the grid with lines `xs` and `ys`, row by row (cell `j * nx + i`).
fn grid_cells(xs: &[f64], ys: &[f64]) -> Vec<Rect> {
    let mut cells = Vec::with_capacity((xs.len() - 1) * (ys.len() - 1));
    for y in ys.windows(2) {
        for x in xs.windows(2) {
            cells.push(Rect {
                x0: x[0],
                x1: x[1],
                y0: y[0],
                y1: y[1],
            });
        }
    }
    cells
}

/// The initial cell a rectangle of the tree lies in (its centre's).
fn l_home(t: &Tree, a: Rect) -> usize {
    let (cx, cy) = a.centre();
    let find = |v: &[f64], p: f64| v.partition_point(|&e| e <= p).clamp(1, v.len() - 1) - 1;
    find(&t.y, cy) * t.nx + find(&t.x, cx)
}

/// Is the segment `a`–`b` inside the union of `cells`? Clips it to each (Liang–Barsky)
/// and checks the parameter intervals cover `[0, 1]` without a gap.
pub fn segment_covered(a: (f64, f64), b: (f64, f64), cells: &[Rect]) -> bool {
    covered_using(a, b, cells, &mut Vec::new())
}

/// [`segment_covered`] with a buffer for the spans (it is asked thousands of times per
/// path).
fn covered_using(
    a: (f64, f64),
    b: (f64, f64),
    cells: &[Rect],
    spans: &mut Vec<(f64, f64)>,
) -> bool {
    spans.clear();
    spans.extend(cells.iter().filter_map(|c| clip(a, b, c)));
    spans.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    let mut reach = 0.0f64;
    let mut started = false;
    for &(t0, t1) in spans.iter() {
        if t0 > reach || (!started && t0 > 0.0) {
            return false;
        }
        started = true;
        reach = reach.max(t1);
        if reach >= 1.0 {
            return true;
        }
    }
    false
}

#[derive(PartialEq)]
struct Open(f64, usize);
impl Eq for Open {}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        o.0.total_cmp(&self.0)
    }
}

/// A* over alive leaves whose label passes `ok`, from any of `starts` to any of `goals`.
/// Entering leaf `m` costs `weight(m)` times the step's length (FREE 1; MIXED more,
/// steering routes through FREE cells and through MIXED cells that can still be split).
fn route(
    tree: &Tree,
    starts: &[usize],
    goals: &[usize],
    ok: impl Fn(CellLabel) -> bool,
    goal: (f64, f64),
    weight: impl Fn(usize) -> f64,
) -> Option<Vec<usize>> {
    // Dense arrays over every leaf ever made: cheaper than maps at these sizes.
    let n = tree.leaves.len();
    let mut is_goal = vec![false; n];
    goals.iter().for_each(|&l| is_goal[l] = true);
    let mut g = vec![f64::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    let h = |l: usize| {
        let (cx, cy) = tree.leaves[l].rect.centre();
        dist(cx - goal.0, cy - goal.1)
    };
    for &s in starts {
        if ok(tree.leaves[s].label) {
            g[s] = 0.0;
            open.push(Open(h(s), s));
        }
    }
    while let Some(Open(_, l)) = open.pop() {
        if closed[l] {
            continue;
        }
        closed[l] = true;
        if is_goal[l] {
            let mut path = vec![l];
            let mut cur = l;
            while parent[cur] != usize::MAX {
                cur = parent[cur];
                path.push(cur);
            }
            path.reverse();
            return Some(path);
        }
        let gl = g[l];
        let (ax, ay) = tree.leaves[l].rect.centre();
        for &m in tree.neighbours_of(l) {
            let lm = tree.leaves[m].label;
            if !ok(lm) || closed[m] {
                continue;
            }
            let (bx, by) = tree.leaves[m].rect.centre();
            let w = weight(m);
            let ng = gl + w * dist(ax - bx, ay - by);
            if ng < g[m] {
                g[m] = ng;
                parent[m] = l;
                open.push(Open(ng + h(m), m));
            }
        }
    }
    None
}

/// The full blocker search for the MIXED cells among `cells` that had only the quick
/// one (see [`CertifiedConfig::quick_probe_budget`]). Did it block any?
fn deepen(tree: &mut Tree, lab: &mut Labeller, cells: &[usize]) -> bool {
    if !lab.search_blockers {
        return false;
    }
    let shallow: Vec<usize> = cells
        .iter()
        .copied()
        .filter(|&l| tree.leaves[l].label == CellLabel::Mixed && !tree.leaves[l].searched)
        .collect();
    if shallow.is_empty() {
        return false;
    }
    let rects: Vec<Rect> = shallow.iter().map(|&l| tree.leaves[l].rect).collect();
    let masks: Vec<u64> = shallow.iter().map(|&l| tree.leaves[l].allowed).collect();
    let mut blocked = false;
    for (&l, b) in shallow.iter().zip(lab.deep_blockers(&rects, &masks)) {
        tree.leaves[l].searched = true;
        if let Some(b) = b {
            tree.leaves[l].label = CellLabel::Blocked;
            tree.leaves[l].blocker = Some(Box::new(b));
            blocked = true;
        }
    }
    blocked
}

/// Leaves reachable from `starts` through leaves whose label passes `ok`.
fn reachable(tree: &Tree, starts: &[usize], ok: impl Fn(CellLabel) -> bool) -> Vec<usize> {
    let mut seen = vec![false; tree.leaves.len()];
    let mut stack: Vec<usize> = starts
        .iter()
        .copied()
        .filter(|&s| ok(tree.leaves[s].label))
        .collect();
    stack.iter().for_each(|&s| seen[s] = true);
    let mut v = stack.clone();
    while let Some(l) = stack.pop() {
        for &m in tree.neighbours_of(l) {
            if ok(tree.leaves[m].label) && !seen[m] {
                seen[m] = true;
                stack.push(m);
                v.push(m);
            }
        }
    }
    v.sort_unstable();
    v.dedup();
    v
}

/// The segment two edge-adjacent rectangles share.
fn shared_edge(a: &Rect, b: &Rect) -> ((f64, f64), (f64, f64)) {
    if a.x1 == b.x0 || b.x1 == a.x0 {
        let x = if a.x1 == b.x0 { a.x1 } else { a.x0 };
        ((x, a.y0.max(b.y0)), (x, a.y1.min(b.y1)))
    } else {
        let y = if a.y1 == b.y0 { a.y1 } else { a.y0 };
        ((a.x0.max(b.x0), y), (a.x1.min(b.x1), y))
    }
}

/// The point of the axis-aligned segment `p`–`q` that minimises the distance from `a`
/// plus the distance to `b`: where the straight line from `a` to `b` (or to `b`
/// mirrored across the segment's line, when both lie on one side) crosses that line,
/// clamped to the segment (the sum is convex along it).
fn best_on_segment(a: (f64, f64), b: (f64, f64), p: (f64, f64), q: (f64, f64)) -> (f64, f64) {
    // Work in (u, v): u along the segment, v across it.
    let vertical = p.0 == q.0;
    let uv = |x: (f64, f64)| if vertical { (x.1, x.0) } else { (x.0, x.1) };
    let (pu, c) = uv(p);
    let (qu, _) = uv(q);
    let (au, av) = uv(a);
    let (bu, mut bv) = uv(b);
    if (av - c) * (bv - c) > 0.0 {
        bv = 2.0 * c - bv;
    }
    let u = if av == bv {
        0.5 * (au + bu)
    } else {
        au + (bu - au) * (c - av) / (bv - av)
    };
    let u = u.clamp(pu.min(qu), pu.max(qu));
    if vertical {
        (c, u)
    } else {
        (u, c)
    }
}

/// A path through the FREE cells `cells` (consecutive ones adjacent): start, one point
/// on each shared edge, goal. The edge points are pulled taut (each moved along its
/// edge to shorten its two segments, a few sweeps), then the path is shortened where
/// a straight segment stays in the cells' union. Consecutive points always share a
/// cell, and every returned segment was checked with [`segment_covered`].
fn path_through(cells: &[Rect], start: (f64, f64), goal: (f64, f64)) -> Option<Vec<(f64, f64)>> {
    let portals: Vec<_> = cells
        .windows(2)
        .map(|p| shared_edge(&p[0], &p[1]))
        .collect();
    let mut w = vec![start];
    for &(p, q) in &portals {
        w.push((0.5 * (p.0 + q.0), 0.5 * (p.1 + q.1)));
    }
    w.push(goal);
    for _ in 0..32 {
        let mut moved = 0.0f64;
        for k in 1..w.len() - 1 {
            let (p, q) = portals[k - 1];
            let n = best_on_segment(w[k - 1], w[k + 1], p, q);
            moved = moved.max(dist(n.0 - w[k].0, n.1 - w[k].1));
            w[k] = n;
        }
        if moved < 1e-9 {
            break;
        }
    }
    // Waypoint k lies on cell k-1's and cell k's boundary; a segment w[i]..w[j] can only
    // use cells i-1 ..= j (clamped), which keeps the check local.
    let cells_for = |i: usize, j: usize| &cells[i.saturating_sub(1)..j.min(cells.len())];
    let mut out = vec![w[0]];
    let mut spans = Vec::new();
    let mut i = 0;
    while i + 1 < w.len() {
        let mut best = i + 1;
        let far = (i + 64).min(w.len() - 1);
        for j in i + 2..=far {
            if !covered_using(w[i], w[j], cells_for(i, j), &mut spans) {
                break;
            }
            best = j;
        }
        if !covered_using(w[i], w[best], cells_for(i, best), &mut spans) {
            return None;
        }
        out.push(w[best]);
        i = best;
    }
    Some(out)
}

/// Plans with proofs; see the module docs. `start` and `goal` are taken at their x, y.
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
    let b = problem.bounds;
    let (s, g) = ((start.x, start.y), (goal.x, goal.y));
    let inside =
        |p: (f64, f64)| b.min.x <= p.0 && p.0 <= b.max.x && b.min.y <= p.1 && p.1 <= b.max.y;
    let finish = |status: CertifiedStatus, lab: &Labeller, tree: Option<&Tree>, rounds: usize| {
        let mut st = CertifiedStats {
            box_queries: lab.box_queries,
            rounds,
            seconds: secs(t0.elapsed()),
            ..Default::default()
        };
        let mut free_cells = Vec::new();
        if let Some(t) = tree {
            free_cells = t
                .leaves
                .iter()
                .filter(|l| l.is_leaf() && l.label == CellLabel::Free)
                .map(|l| l.rect)
                .collect();
            st.min_cell = f64::INFINITY;
            for l in t.leaves.iter().filter(|l| l.is_leaf()) {
                st.cells += 1;
                st.min_cell = st.min_cell.min(l.rect.size());
                match l.label {
                    CellLabel::Free => st.free += 1,
                    CellLabel::Blocked => st.blocked += 1,
                    CellLabel::Mixed => st.mixed += 1,
                }
            }
        }
        CertifiedResult {
            status,
            stats: st,
            free_cells,
        }
    };
    if !inside(s) {
        let st = CertifiedStatus::InvalidStart {
            reason: "the start is outside the bounds".into(),
            blocker: None,
        };
        return finish(st, &lab, None, 0);
    }
    if !inside(g) {
        let st = CertifiedStatus::InvalidGoal {
            reason: "the goal is outside the bounds".into(),
            blocker: None,
        };
        return finish(st, &lab, None, 0);
    }
    if let Some(bl) = lab.point_blocker(s.0, s.1) {
        let st = CertifiedStatus::InvalidStart {
            reason: "the start is within R of certainly forbidden space".into(),
            blocker: Some(bl),
        };
        return finish(st, &lab, None, 0);
    }
    if let Some(bl) = lab.point_blocker(g.0, g.1) {
        let st = CertifiedStatus::InvalidGoal {
            reason: "the goal is within R of certainly forbidden space".into(),
            blocker: Some(bl),
        };
        return finish(st, &lab, None, 0);
    }

    // Initial grid: cells no larger than R (so a single forbidden box can block one),
    // and no smaller than the minimum cell.
    let r = problem.body.radius();
    let (w, h) = (b.max.x - b.min.x, b.max.y - b.min.y);
    let s0 = if r > 0.0 {
        r.max(cfg.min_cell)
    } else {
        (w.max(h) / 16.0).max(cfg.min_cell)
    };
    let nx = ((w / s0).ceil() as usize).max(1);
    let ny = ((h / s0).ceil() as usize).max(1);
    let xs: Vec<f64> = (0..=nx)
        .map(|i| {
            if i == nx {
                b.max.x
            } else {
                b.min.x + w * (i as f64 / nx as f64)
            }
        })
        .collect();
    let ys: Vec<f64> = (0..=ny)
        .map(|j| {
            if j == ny {
                b.max.y
            } else {
                b.min.y + h * (j as f64 / ny as f64)
            }
        })
        .collect();
    let rects = grid_cells(&xs, &ys);
    // Blocks of BLOCK x BLOCK initial cells first: a region that allows a block's
    // neighbourhood allows each of its cells', so far from every region one query
    // answers for 64 cells.
    let (bx, by) = (nx.div_ceil(BLOCK), ny.div_ceil(BLOCK));
    let blocks: Vec<Rect> = (0..by)
        .flat_map(|j| (0..bx).map(move |i| (i, j)))
        .map(|(i, j)| Rect {
            x0: xs[i * BLOCK],
            x1: xs[((i + 1) * BLOCK).min(nx)],
            y0: ys[j * BLOCK],
            y1: ys[((j + 1) * BLOCK).min(ny)],
        })
        .collect();
    let block_masks = lab.allowed_masks(&blocks);
    let inherited: Vec<u64> = (0..nx * ny)
        .map(|k| block_masks[(k / nx / BLOCK) * bx + (k % nx) / BLOCK])
        .collect();
    let labels = lab.label(&rects, &inherited);
    let mut tree = Tree::new(xs, ys, rects, labels, &lab);

    let splittable = |t: &Tree, l: usize| {
        t.leaves[l].label == CellLabel::Mixed && t.leaves[l].rect.size() / 2.0 >= cfg.min_cell
    };
    let mut rounds = 0;
    loop {
        rounds += 1;
        let sl = tree.leaves_at(s.0, s.1);
        let gl = tree.leaves_at(g.0, g.1);
        if let Some(&l) = sl
            .iter()
            .find(|&&l| tree.leaves[l].label == CellLabel::Blocked)
        {
            let st = CertifiedStatus::InvalidStart {
                reason: "the start lies in a blocked cell".into(),
                blocker: tree.leaves[l].blocker.as_deref().cloned(),
            };
            return finish(st, &lab, Some(&tree), rounds);
        }
        if let Some(&l) = gl
            .iter()
            .find(|&&l| tree.leaves[l].label == CellLabel::Blocked)
        {
            let st = CertifiedStatus::InvalidGoal {
                reason: "the goal lies in a blocked cell".into(),
                blocker: tree.leaves[l].blocker.as_deref().cloned(),
            };
            return finish(st, &lab, Some(&tree), rounds);
        }
        // Proved safe: a route through FREE cells.
        let free_path = |tree: &Tree| {
            let cells = route(tree, &sl, &gl, |c| c == CellLabel::Free, g, |_| 1.0)?;
            let rects: Vec<Rect> = cells.iter().map(|&l| tree.leaves[l].rect).collect();
            let p = path_through(&rects, s, g)?;
            let path: Vec<Point> = p
                .iter()
                .map(|&(x, y)| Point::new(x, y, problem.planning_height))
                .collect();
            Some((path_length(&path), path, cells, rects))
        };
        if let Some(mut best) = free_path(&tree) {
            // Tighten: the MIXED cells along the corridor are where the path keeps its
            // margin; split them a few times and keep the shortest proved path. Only
            // FREE cells matter now, so no blocker searches.
            lab.search_blockers = false;
            for _ in 0..cfg.tighten_rounds {
                let mut todo: Vec<usize> = best
                    .2
                    .iter()
                    .flat_map(|&l| tree.neighbours_of(l).iter().copied())
                    .filter(|&m| tree.alive(m) && splittable(&tree, m))
                    .collect();
                todo.sort_unstable();
                todo.dedup();
                let alive = tree.leaves.iter().filter(|l| l.is_leaf()).count();
                if todo.is_empty()
                    || alive + 3 * todo.len() > cfg.max_cells
                    || t0.elapsed() > cfg.time_limit
                {
                    break;
                }
                tree.split_all(&todo, &mut lab);
                // Only MIXED cells were split: the old corridor is still all leaves.
                if let Some(next) = free_path(&tree).filter(|n| n.0 < best.0) {
                    best = next;
                }
            }
            let (length, path, _, rects) = best;
            let st = CertifiedStatus::Found {
                path,
                length,
                proof: PathProof { cells: rects },
            };
            return finish(st, &lab, Some(&tree), rounds);
        }
        // Proved impossible: the goal is not even reachable through MIXED cells.
        let open = |c: CellLabel| c != CellLabel::Blocked;
        // MIXED cells cost 4 times their length. (Steering away from minimum-size ones
        // as well was tried: it refines one route per round and is slower to conclude.)
        let weight = |m: usize| {
            if tree.leaves[m].label == CellLabel::Mixed {
                4.0
            } else {
                1.0
            }
        };
        let Some(best) = route(&tree, &sl, &gl, open, g, weight) else {
            let comp = reachable(&tree, &sl, open);
            let compset: HashSet<usize> = comp.iter().copied().collect();
            let mut wall = Vec::new();
            let mut wall_seen = HashSet::new();
            for &l in &comp {
                for &m in tree.neighbours_of(l) {
                    if !compset.contains(&m) && wall_seen.insert(m) {
                        if let Some(bl) = tree.leaves[m].blocker.as_deref() {
                            wall.push((tree.leaves[m].rect, bl.clone()));
                        }
                    }
                }
            }
            let reach = comp
                .iter()
                .map(|&l| (tree.leaves[l].rect, tree.leaves[l].label))
                .collect();
            let st = CertifiedStatus::Infeasible {
                proof: InfeasibilityProof {
                    reachable: reach,
                    wall,
                },
            };
            return finish(st, &lab, Some(&tree), rounds);
        };
        // The route's MIXED cells that had only the quick search get the full one
        // before any is split; one found blocked sends the next round round it.
        if deepen(&mut tree, &mut lab, &best) {
            continue;
        }
        let on_route: Vec<usize> = best
            .iter()
            .copied()
            .filter(|&l| tree.leaves[l].label == CellLabel::Mixed)
            .collect();
        let mut todo: Vec<usize> = on_route
            .iter()
            .copied()
            .filter(|&l| splittable(&tree, l))
            .collect();
        if todo.is_empty() {
            // The best route is stuck on minimum-size cells: refine the rest of the
            // component that separates or joins start and goal, after the full blocker
            // search of its cells (a blocked one may already separate them).
            let component = reachable(&tree, &sl, open);
            if deepen(&mut tree, &mut lab, &component) {
                continue;
            }
            todo = component
                .into_iter()
                .filter(|&l| splittable(&tree, l))
                .collect();
        }
        let alive = tree.leaves.iter().filter(|l| l.is_leaf()).count();
        let out_of = if todo.is_empty() {
            Some(format!(
                "every MIXED cell in the way is at the minimum size {} m",
                cfg.min_cell
            ))
        } else if alive + 3 * todo.len() > cfg.max_cells {
            Some(format!("the cell budget ({}) is spent", cfg.max_cells))
        } else if t0.elapsed() > cfg.time_limit {
            Some(format!("the time budget ({:?}) is spent", cfg.time_limit))
        } else {
            None
        };
        if let Some(reason) = out_of {
            let mixed_cells = on_route.iter().map(|&l| tree.leaves[l].rect).collect();
            let mut st = finish(
                CertifiedStatus::Undecided {
                    reason,
                    mixed_cells,
                    min_cell: 0.0,
                },
                &lab,
                Some(&tree),
                rounds,
            );
            if let CertifiedStatus::Undecided { min_cell, .. } = &mut st.status {
                *min_cell = st.stats.min_cell;
            }
            return st;
        }
        tree.split_all(&todo, &mut lab);
    }
}

/// The proof (or not) that a path is safe against the regions.
#[derive(Clone, Debug, Serialize)]
pub struct SweptCertificate {
    /// Every box covering the swept body was Allowed by every region.
    pub ok: bool,
    /// Boxes that every region allowed.
    pub allowed_boxes: usize,
    /// Boxes at the minimum size that some region did not allow (empty when `ok`).
    pub unproved: Vec<Aabb>,
    /// Box queries asked.
    pub box_queries: usize,
}

fn seg_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p.0 - (a.0 + t * dx), p.1 - (a.1 + t * dy))
}

/// Covers the body swept along each segment of `path` (x, y at `planning_height`)
/// with boxes on which every region answers Allowed, splitting boxes that are not
/// down to `min_box`. `ok` is a proof that every state on the path keeps more than
/// `R` from every forbidden point of the regions (static shapes can be passed in as
/// [`crate::region::ShapeRegion`]s).
pub fn certify_swept(
    path: &[Point],
    regions: &mut [&mut dyn Region],
    body: Body,
    planning_height: f64,
    min_box: f64,
) -> SweptCertificate {
    let r = body.radius() + SLACK;
    let (z0, z1) = body.z_band(planning_height, body.radius());
    let (z0, z1) = (z0 - SLACK, z1 + SLACK);
    let mut cert = SweptCertificate {
        ok: true,
        allowed_boxes: 0,
        unproved: Vec::new(),
        box_queries: 0,
    };
    // Pieces no longer than 2R, so their boxes hug the segment.
    let mut pieces = Vec::new();
    for w in path.windows(2) {
        let (a, b) = ((w[0].x, w[0].y), (w[1].x, w[1].y));
        let n = (((b.0 - a.0).hypot(b.1 - a.1) / (2.0 * r)).ceil() as usize).max(1);
        for k in 0..n {
            let (t0, t1) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
            let p = |t: f64| (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            pieces.push((p(t0), p(t1)));
        }
    }
    if path.len() == 1 {
        let p = (path[0].x, path[0].y);
        pieces.push((p, p));
    }
    for (a, b) in pieces {
        let mut level = vec![Rect {
            x0: a.0.min(b.0) - r,
            x1: a.0.max(b.0) + r,
            y0: a.1.min(b.1) - r,
            y1: a.1.max(b.1) + r,
        }];
        while !level.is_empty() {
            let boxes: Vec<Aabb> = level.iter().map(|c| c.to_box(SLACK, z0, z1)).collect();
            let mut allowed = vec![true; level.len()];
            for reg in regions.iter_mut() {
                cert.box_queries += boxes.len();
                for (ok, v) in allowed.iter_mut().zip(reg.classify_boxes(&boxes)) {
                    *ok &= v == BoxVerdict::Allowed;
                }
            }
            let mut next = Vec::new();
            for (c, ok) in level.iter().zip(allowed) {
                if ok {
                    cert.allowed_boxes += 1;
                } else if c.size() / 2.0 >= min_box {
                    // Keep only quadrants that meet the swept disk (1-Lipschitz bound).
                    for k in c.split4() {
                        if seg_distance(k.centre(), a, b) - k.half_diag() <= r {
                            next.push(k);
                        }
                    }
                } else {
                    cert.ok = false;
                    cert.unproved.push(c.to_box(0.0, z0, z1));
                }
            }
            level = next;
        }
    }
    cert
}

/// Checks a found path's proof again, on its own: every segment lies in the union of
/// `cells` ([`segment_covered`]), and every region answers Allowed on each cell grown
/// by `R` (plus [`SLACK`]) over the body's band, so the body at every state of the path
/// keeps more than `R` from every forbidden point of the regions. (Static shapes are
/// not asked again: the cells' static clearance came from exact distances.)
pub fn certify_cells(
    path: &[Point],
    cells: &[Rect],
    regions: &mut [&mut dyn Region],
    body: Body,
    planning_height: f64,
) -> SweptCertificate {
    let r = body.radius() + SLACK;
    let (z0, z1) = body.z_band(planning_height, body.radius());
    let boxes: Vec<Aabb> = cells
        .iter()
        .map(|c| c.to_box(r, z0 - SLACK, z1 + SLACK))
        .collect();
    let covered = path
        .windows(2)
        .all(|w| segment_covered((w[0].x, w[0].y), (w[1].x, w[1].y), cells))
        && path
            .first()
            .is_some_and(|p| cells.iter().any(|c| c.contains(p.x, p.y)));
    let mut allowed = vec![true; boxes.len()];
    let mut box_queries = 0;
    for reg in regions.iter_mut() {
        box_queries += boxes.len();
        for (a, v) in allowed.iter_mut().zip(reg.classify_boxes(&boxes)) {
            *a &= v == BoxVerdict::Allowed;
        }
    }
    let unproved: Vec<Aabb> = boxes
        .iter()
        .zip(&allowed)
        .filter(|(_, a)| !**a)
        .map(|(b, _)| *b)
        .collect();
    SweptCertificate {
        ok: covered && unproved.is_empty(),
        allowed_boxes: boxes.len() - unproved.len(),
        unproved,
        box_queries,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The kept neighbour lists are what a fresh search finds, and symmetric, after
    /// rounds of random splits (neighbours split in the same batch included): the
    /// cache is cleared for exactly the leaves whose neighbours change.
    #[test]
    fn kept_neighbour_lists_stay_those_a_fresh_search_finds() {
        let statics = Statics::new(&[], Body::Sphere { radius: 0.2 }, 0.1);
        let mut regions: Vec<&mut dyn Region> = Vec::new();
        let mut lab = Labeller::new(&mut regions, &statics, 0.01, 8, 8);
        let xs: Vec<f64> = (0..=5).map(|i| i as f64 * 0.5).collect();
        let ys: Vec<f64> = (0..=4).map(|j| j as f64 * 0.5).collect();
        let rects = grid_cells(&xs, &ys);
        let labels = lab.label(&rects, &vec![0; rects.len()]);
        let mut tree = Tree::new(xs, ys, rects, labels, &lab);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for round in 0..6 {
            let alive: Vec<usize> = (0..tree.leaves.len()).filter(|&l| tree.alive(l)).collect();
            // Ask every leaf first so that every list is kept before the splits.
            for &l in &alive {
                tree.neighbours_of(l);
            }
            let mut batch: Vec<usize> = alive
                .iter()
                .copied()
                .filter(|_| rng.random_bool(0.3))
                .collect();
            // A leaf and one of its neighbours in the same batch.
            let pair = alive[rng.random_range(0..alive.len())];
            batch.push(pair);
            batch.extend(tree.neighbours_of(pair).first().copied());
            batch.sort_unstable();
            batch.dedup();
            tree.split_all(&batch, &mut lab);
            for l in (0..tree.leaves.len()).filter(|&l| tree.alive(l)) {
                let kept = tree.neighbours_of(l).to_vec();
                assert_eq!(kept, tree.find_neighbours(l), "round {round}, leaf {l}");
                for &m in &kept {
                    assert!(tree.alive(m), "round {round}: {l} lists split leaf {m}");
                    assert!(tree.find_neighbours(m).contains(&l), "{l} -> {m} one way");
                }
            }
        }
        assert!(tree.leaves.len() > 100, "{} leaves", tree.leaves.len());
    }
}
