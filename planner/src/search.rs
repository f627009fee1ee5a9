//! A* over a graph of dense node ids `0..n`.
//!
//! It knows nothing of grids or robots: the caller's world enters through the
//! closures. Costs must be non-negative and the heuristic must not overestimate the
//! remaining cost, or the path found may not be the shortest.
//!
//! ```
//! use stpr_planner::search::{astar, Outcome};
//! // A line 0 - 1 - 2 - 3 with unit costs.
//! let out = astar(
//!     4,
//!     0,
//!     |n, succ| { if n > 0 { succ.push((n - 1, 1.0)) } if n < 3 { succ.push((n + 1, 1.0)) } },
//!     |n| (3 - n) as f64,
//!     |n| n == 3,
//!     None,
//! );
//! let Outcome::Found { path, cost, .. } = out else { panic!() };
//! assert_eq!((path, cost), (vec![0, 1, 2, 3], 3.0));
//! ```

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::time::Instant;

/// How a search ended. "No path" is a value, not an error.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Found {
        path: Vec<usize>,
        cost: f64,
        expanded: usize,
        generated: usize,
    },
    /// The open list ran dry: no goal is reachable. A proof on this graph.
    Exhausted { expanded: usize, generated: usize },
    /// The deadline passed first.
    OutOfTime { expanded: usize, generated: usize },
}

#[derive(Clone, Copy)]
struct Entry {
    f: f64,
    g: f64,
    node: u32,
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
        o.f.total_cmp(&self.f).then(self.g.total_cmp(&o.g))
    }
}

const NO_PARENT: u32 = u32::MAX;

/// A* from `start` over nodes `0..n`. `successors(node, out)` pushes `(next, cost)`.
pub fn astar(
    n: usize,
    start: usize,
    mut successors: impl FnMut(usize, &mut Vec<(usize, f64)>),
    heuristic: impl Fn(usize) -> f64,
    success: impl Fn(usize) -> bool,
    deadline: Option<Instant>,
) -> Outcome {
    assert!(n < u32::MAX as usize && start < n);
    let mut g = vec![f64::INFINITY; n];
    let mut parent = vec![NO_PARENT; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    let mut succ = Vec::with_capacity(26);
    g[start] = 0.0;
    open.push(Entry {
        f: heuristic(start),
        g: 0.0,
        node: start as u32,
    });
    let (mut expanded, mut generated) = (0usize, 1usize);
    while let Some(Entry { g: gn, node, .. }) = open.pop() {
        let node = node as usize;
        if closed[node] || gn > g[node] {
            continue; // a stale entry: this node was reached more cheaply since
        }
        if success(node) {
            let mut path = vec![node];
            let mut cur = node;
            while parent[cur] != NO_PARENT {
                cur = parent[cur] as usize;
                path.push(cur);
            }
            path.reverse();
            return Outcome::Found {
                path,
                cost: gn,
                expanded,
                generated,
            };
        }
        closed[node] = true;
        expanded += 1;
        if expanded % 4096 == 0 && deadline.is_some_and(|d| Instant::now() >= d) {
            return Outcome::OutOfTime {
                expanded,
                generated,
            };
        }
        succ.clear();
        successors(node, &mut succ);
        for &(next, cost) in &succ {
            if closed[next] {
                continue;
            }
            let ng = gn + cost;
            if ng < g[next] {
                g[next] = ng;
                parent[next] = node as u32;
                generated += 1;
                open.push(Entry {
                    f: ng + heuristic(next),
                    g: ng,
                    node: next as u32,
                });
            }
        }
    }
    Outcome::Exhausted {
        expanded,
        generated,
    }
}
