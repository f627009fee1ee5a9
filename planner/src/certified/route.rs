//! Routes over the quadtree's leaves: [`search::astar`] on the leaf graph, where a
//! step between edge-adjacent leaves costs the distance between their centres times
//! the weight of the leaf entered.

use crate::cells::{dist, CellLabel};
use crate::search::{self, SearchOutcome};

use super::quadtree::Tree;

/// The cheapest route of leaves whose label passes `ok`, from any of `starts` to any of
/// `goals`, heading for the point `goal`. Entering leaf `m` costs `weight(m)` (at
/// least one) times the step's length: FREE 1, MIXED more, which steers routes through
/// FREE cells. The heuristic is the straight-line distance from a leaf's centre to `goal`:
/// a guide (it can overestimate by half a goal leaf's diagonal), so a route is short,
/// not always the shortest; nothing proved rests on its length. Steps go between
/// leaves that share an edge, and with `corners` also between leaves that meet at a
/// corner only (a path through FREE cells may pass through that point; an
/// infeasibility proof walks edges only, see the module docs of [`super`]).
pub(super) fn route(
    tree: &Tree,
    starts: &[usize],
    goals: &[usize],
    ok: impl Fn(CellLabel) -> bool,
    goal: (f64, f64),
    weight: impl Fn(usize) -> f64,
    corners: bool,
) -> Option<Vec<usize>> {
    let n = tree.leaves.len();
    let mut is_goal = vec![false; n];
    goals.iter().for_each(|&l| is_goal[l] = true);
    let starts: Vec<usize> = starts
        .iter()
        .copied()
        .filter(|&s| ok(tree.leaves[s].label))
        .collect();
    let centre = |l: usize| tree.leaves[l].rect.centre();
    let successors = |l: usize, out: &mut Vec<(usize, f64)>| {
        let (ax, ay) = centre(l);
        let mut step = |m: usize| {
            if ok(tree.leaves[m].label) {
                let (bx, by) = centre(m);
                out.push((m, weight(m) * dist(ax - bx, ay - by)));
            }
        };
        tree.neighbours_of(l).iter().for_each(|&m| step(m));
        if corners {
            tree.corner_neighbours(l).into_iter().for_each(step);
        }
    };
    let heuristic = |l: usize| {
        let (cx, cy) = centre(l);
        dist(cx - goal.0, cy - goal.1)
    };
    match search::astar(n, &starts, successors, heuristic, |l| is_goal[l], None) {
        SearchOutcome::Found { path, .. } => Some(path),
        SearchOutcome::Exhausted { .. } | SearchOutcome::OutOfTime { .. } => None,
    }
}
