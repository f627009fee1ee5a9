//! The cells of certified planning: a forest of quadtrees over the bounds, each leaf
//! labelled FREE, BLOCKED or MIXED by [`Labeller`], with the neighbour lists the
//! route search walks and the blocker searches that can turn a MIXED leaf BLOCKED.

use std::cell::OnceCell;

use crate::cells::{Blocker, CellLabel, Labeller, Rect};
use crate::geometry::Aabb;

pub(super) struct Leaf {
    pub(super) rect: Rect,
    pub(super) label: CellLabel,
    /// Regions (bit k) that allow this cell's whole neighbourhood: its children's too.
    allowed: u64,
    pub(super) blocker: Option<Box<Blocker>>,
    /// Had the full blocker search, or needs none (not MIXED).
    searched: bool,
    /// Index of its first child once split (the four are consecutive); `NONE` while a leaf.
    kids: usize,
}

const NONE: usize = usize::MAX;

impl Leaf {
    /// Not split (yet).
    pub(super) fn is_leaf(&self) -> bool {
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
pub(super) struct Tree {
    pub(super) leaves: Vec<Leaf>,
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

    pub(super) fn alive(&self, l: usize) -> bool {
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

    pub(super) fn leaves_at(&self, px: f64, py: f64) -> Vec<usize> {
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
        let h = initial_cell_of(self, a);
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

    /// Leaves that meet leaf `l` only at one of its corners (a path may pass through
    /// that point from one to the other).
    pub(super) fn corner_neighbours(&self, l: usize) -> Vec<usize> {
        let a = self.leaves[l].rect;
        let mut out = Vec::new();
        for (x, y) in a.corners() {
            for m in self.leaves_at(x, y) {
                let b = self.leaves[m].rect;
                let only_corner = (b.x1 == a.x0 || b.x0 == a.x1) && (b.y1 == a.y0 || b.y0 == a.y1);
                if m != l && only_corner && !out.contains(&m) {
                    out.push(m);
                }
            }
        }
        out
    }

    /// The neighbours of leaf `l` ([`Tree::find_neighbours`]), kept.
    pub(super) fn neighbours_of(&self, l: usize) -> &[usize] {
        self.around[l].get_or_init(|| self.find_neighbours(l).into_boxed_slice())
    }

    fn push(&mut self, leaf: Leaf) {
        self.leaves.push(leaf);
        self.around.push(OnceCell::new());
    }

    /// Splits each leaf of `ls` into its quadrants, labelling all of them in one batch.
    pub(super) fn split_all(&mut self, ls: &[usize], lab: &mut Labeller) {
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
fn initial_cell_of(t: &Tree, a: Rect) -> usize {
    let (cx, cy) = a.centre();
    let find = |v: &[f64], p: f64| v.partition_point(|&e| e <= p).clamp(1, v.len() - 1) - 1;
    find(&t.y, cy) * t.nx + find(&t.x, cx)
}

/// Initial cells per side of the blocks asked first (see [`Tree::initial`]).
const BLOCK: usize = 8;

impl Tree {
    /// The first cells over `b`: a grid of cells no larger than `radius` (so that one
    /// forbidden box can block a cell) and no smaller than `min_cell`, labelled. Blocks
    /// of BLOCK x BLOCK initial cells are asked first: a region that allows a block's
    /// neighbourhood allows each of its cells', so far from every region one query
    /// answers for 64 cells.
    pub(super) fn initial(b: &Aabb, radius: f64, min_cell: f64, lab: &mut Labeller) -> Tree {
        let (w, h) = (b.max.x - b.min.x, b.max.y - b.min.y);
        let s0 = if radius > 0.0 {
            radius.max(min_cell)
        } else {
            (w.max(h) / 16.0).max(min_cell)
        };
        let nx = ((w / s0).ceil() as usize).max(1);
        let ny = ((h / s0).ceil() as usize).max(1);
        // The last line is the bound itself, not a sum that may round past it.
        let lines = |n: usize, lo: f64, hi: f64| -> Vec<f64> {
            (0..=n)
                .map(|i| {
                    if i == n {
                        hi
                    } else {
                        lo + (hi - lo) * (i as f64 / n as f64)
                    }
                })
                .collect()
        };
        let xs = lines(nx, b.min.x, b.max.x);
        let ys = lines(ny, b.min.y, b.max.y);
        let rects = grid_cells(&xs, &ys);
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
        Tree::new(xs, ys, rects, labels, lab)
    }

    /// The leaves (not split), alive now.
    pub(super) fn live_leaves(&self) -> impl Iterator<Item = &Leaf> {
        self.leaves.iter().filter(|l| l.is_leaf())
    }

    /// How many leaves there are: each split turns one leaf into four.
    pub(super) fn leaf_count(&self) -> usize {
        let roots = self.nx * self.ny;
        self.leaves.len() - (self.leaves.len() - roots) / 4
    }

    /// The full blocker search for the MIXED cells among `cells` that had only the quick
    /// one (see [`CertifiedConfig::quick_probe_budget`]). Did it block any?
    pub(super) fn deepen(&mut self, lab: &mut Labeller, cells: &[usize]) -> bool {
        if !lab.search_blockers {
            return false;
        }
        let shallow: Vec<usize> = cells
            .iter()
            .copied()
            .filter(|&l| self.leaves[l].label == CellLabel::Mixed && !self.leaves[l].searched)
            .collect();
        if shallow.is_empty() {
            return false;
        }
        let rects: Vec<Rect> = shallow.iter().map(|&l| self.leaves[l].rect).collect();
        let masks: Vec<u64> = shallow.iter().map(|&l| self.leaves[l].allowed).collect();
        let mut blocked = false;
        for (&l, b) in shallow.iter().zip(lab.deep_blockers(&rects, &masks)) {
            self.leaves[l].searched = true;
            if let Some(b) = b {
                self.leaves[l].label = CellLabel::Blocked;
                self.leaves[l].blocker = Some(Box::new(b));
                blocked = true;
            }
        }
        blocked
    }

    /// Leaves reachable from `starts` through leaves whose label passes `ok`.
    pub(super) fn reachable(&self, starts: &[usize], ok: impl Fn(CellLabel) -> bool) -> Vec<usize> {
        let mut seen = vec![false; self.leaves.len()];
        let mut stack: Vec<usize> = starts
            .iter()
            .copied()
            .filter(|&s| ok(self.leaves[s].label))
            .collect();
        stack.iter().for_each(|&s| seen[s] = true);
        let mut v = stack.clone();
        while let Some(l) = stack.pop() {
            for &m in self.neighbours_of(l) {
                if ok(self.leaves[m].label) && !seen[m] {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::Body;
    use crate::region::Region;
    use crate::statics::Statics;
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
