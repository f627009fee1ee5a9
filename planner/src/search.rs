//! A* over a graph of dense node ids `0..n`.
//!
//! It knows nothing of grids or robots: the caller's world enters through the
//! closures. Costs must be non-negative and the heuristic must not overestimate the
//! remaining cost, or the path found may not be the shortest.
//!
//! ```
//! use stpr_planner::search::{astar, SearchOutcome};
//! // A line 0 - 1 - 2 - 3 with unit costs.
//! let out = astar(
//!     4,
//!     &[0],
//!     |n, succ| { if n > 0 { succ.push((n - 1, 1.0)) } if n < 3 { succ.push((n + 1, 1.0)) } },
//!     |n| (3 - n) as f64,
//!     |n| n == 3,
//!     None,
//! );
//! let SearchOutcome::Found { path, cost, .. } = out else { panic!() };
//! assert_eq!((path, cost), (vec![0, 1, 2, 3], 3.0));
//! ```

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Instant;

/// How a search ended. "No path" is a value, not an error.
#[derive(Clone, Debug, PartialEq)]
pub enum SearchOutcome {
    /// A cheapest path (within [`F_QUANTUM`]).
    Found {
        /// Nodes from the start to the goal reached.
        path: Vec<usize>,
        /// Its cost.
        cost: f64,
        /// Nodes expanded.
        expanded: usize,
        /// Nodes generated (pushed on the open list).
        generated: usize,
    },
    /// The open list ran dry: no goal is reachable. A proof on this graph.
    Exhausted {
        /// Nodes expanded.
        expanded: usize,
        /// Nodes generated.
        generated: usize,
    },
    /// The deadline passed first.
    OutOfTime {
        /// Nodes expanded.
        expanded: usize,
        /// Nodes generated.
        generated: usize,
    },
}

#[derive(Clone, Copy)]
struct Entry {
    /// f = g + h, rounded to [`F_QUANTUM`]: sums of 1s and sqrt(2)s that are equal in
    /// exact arithmetic differ in their last float bits, and without rounding those
    /// near-ties would defeat the tie-breaking below (measured: 1.8x more expansions
    /// on the MovingAI arena map).
    f: i64,
    g: f64,
    node: u32,
}

/// The resolution of f for ordering; paths that differ by less may be found in either
/// order, so a returned cost can exceed the optimum by at most this much.
pub const F_QUANTUM: f64 = 1e-9;

fn f_key(f: f64) -> i64 {
    (f / F_QUANTUM).round() as i64
}

impl PartialEq for Entry {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on f. Among equal f, prefer the larger g: it is likely nearer the
        // goal, which saves expanding the whole plateau of equal-f nodes.
        o.f.cmp(&self.f).then(self.g.total_cmp(&o.g))
    }
}

const NO_PARENT: u32 = u32::MAX;

/// The eight moves of an 8-connected grid, orthogonal first.
pub const OCTILE_MOVES: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

/// Per-node search state, reused between searches on the same thread. A node's entry
/// counts only when its stamp is the current search's, so a search touches (and pays
/// for) only the nodes it reaches, not all `n`: short searches on big graphs stay cheap.
struct Scratch {
    stamp: Vec<u32>,
    g: Vec<f64>,
    parent: Vec<u32>,
    closed: Vec<bool>,
    current: u32,
}

impl Scratch {
    fn begin(&mut self, n: usize) {
        if self.stamp.len() < n {
            self.stamp.resize(n, 0);
            self.g.resize(n, f64::INFINITY);
            self.parent.resize(n, NO_PARENT);
            self.closed.resize(n, false);
        }
        self.current = self.current.wrapping_add(1);
        if self.current == 0 {
            // The stamp wrapped: old stamps could look current again.
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.current = 1;
        }
    }
    #[inline]
    fn touch(&mut self, i: usize) {
        if self.stamp[i] != self.current {
            self.stamp[i] = self.current;
            self.g[i] = f64::INFINITY;
            self.parent[i] = NO_PARENT;
            self.closed[i] = false;
        }
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = const {
        std::cell::RefCell::new(Scratch { stamp: Vec::new(), g: Vec::new(), parent: Vec::new(), closed: Vec::new(), current: 0 })
    };
}

/// A* from any of `starts` (each at cost 0) over nodes `0..n`, to the first node where
/// `success` holds. `successors(node, out)` pushes `(next, cost)`.
pub fn astar(
    n: usize,
    starts: &[usize],
    mut successors: impl FnMut(usize, &mut Vec<(usize, f64)>),
    heuristic: impl Fn(usize) -> f64,
    success: impl Fn(usize) -> bool,
    deadline: Option<Instant>,
) -> SearchOutcome {
    assert!(n < u32::MAX as usize && starts.iter().all(|&s| s < n));
    SCRATCH.with(|s| match s.try_borrow_mut() {
        Ok(mut s) => search(
            &mut s,
            n,
            starts,
            &mut successors,
            &heuristic,
            &success,
            deadline,
        ),
        // Called again from inside a successor closure: use a scratch of its own.
        Err(_) => {
            let mut own = Scratch {
                stamp: Vec::new(),
                g: Vec::new(),
                parent: Vec::new(),
                closed: Vec::new(),
                current: 0,
            };
            search(
                &mut own,
                n,
                starts,
                &mut successors,
                &heuristic,
                &success,
                deadline,
            )
        }
    })
}

fn search(
    s: &mut Scratch,
    n: usize,
    starts: &[usize],
    successors: &mut impl FnMut(usize, &mut Vec<(usize, f64)>),
    heuristic: &impl Fn(usize) -> f64,
    success: &impl Fn(usize) -> bool,
    deadline: Option<Instant>,
) -> SearchOutcome {
    s.begin(n);
    let mut open = BinaryHeap::new();
    let mut succ = Vec::with_capacity(26);
    for &start in starts {
        s.touch(start);
        s.g[start] = 0.0;
        open.push(Entry {
            f: f_key(heuristic(start)),
            g: 0.0,
            node: start as u32,
        });
    }
    let (mut expanded, mut generated) = (0usize, starts.len());
    while let Some(Entry { g: gn, node, .. }) = open.pop() {
        let node = node as usize;
        if s.closed[node] || gn > s.g[node] {
            continue; // a stale entry: this node was reached more cheaply since
        }
        if success(node) {
            let mut path = vec![node];
            let mut cur = node;
            while s.parent[cur] != NO_PARENT {
                cur = s.parent[cur] as usize;
                path.push(cur);
            }
            path.reverse();
            return SearchOutcome::Found {
                path,
                cost: gn,
                expanded,
                generated,
            };
        }
        s.closed[node] = true;
        expanded += 1;
        if expanded % 4096 == 0 && deadline.is_some_and(|d| Instant::now() >= d) {
            return SearchOutcome::OutOfTime {
                expanded,
                generated,
            };
        }
        succ.clear();
        successors(node, &mut succ);
        for &(next, cost) in &succ {
            s.touch(next);
            if s.closed[next] {
                continue;
            }
            let ng = gn + cost;
            if ng < s.g[next] {
                s.g[next] = ng;
                s.parent[next] = node as u32;
                generated += 1;
                open.push(Entry {
                    f: f_key(ng + heuristic(next)),
                    g: ng,
                    node: next as u32,
                });
            }
        }
    }
    SearchOutcome::Exhausted {
        expanded,
        generated,
    }
}
