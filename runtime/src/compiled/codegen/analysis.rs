//! What the generator may emit without branches, or in two lanes: [`pairable`] (the
//! two-lane pass), [`branchless`] (an `if` whose two sides both run),
//! [`straight_suffixes`] (statements that run as straight code), [`guarded_split`] (a
//! fast path in front of a costly rest), and the node costs that keep each cheap.
//! Nothing here emits code.

use stpr_ir::{Expr, Fun, Func, Ret, Stmt, UnOp};

/// Whether the predicate can have a two-lane pass (see `Gen::eval`): it runs as
/// straight code from its first statement (or up to a guarded rest, which the
/// one-point pass runs where a lane needs it), every operation has a `v128` form (so no
/// math call but the inline `exp` and squaring, no int/float conversion: lane by lane
/// they would cost more fuel a point than the one-point pass), and it is small enough
/// that a second copy of it costs Cranelift little.
pub fn pairable(func: &Func) -> bool {
    let (mut nodes, mut in_lanes) = (0, true);
    // A guarded rest runs in the one-point pass only (see `Gen::eval`).
    let guarded = guarded_split(&func.body);
    let lanes_run = match &guarded {
        Some((front, _)) => front.as_slice(),
        None => &func.body,
    };
    stpr_ir::visit_stmts(lanes_run, &mut |e| {
        nodes += 1;
        in_lanes &= match e {
            Expr::Call(Fun::Exp, args) => args.len() == 1,
            Expr::Call(..) if e.squared().is_some() => true,
            Expr::Call(..) | Expr::Un(UnOp::IToF | UnOp::FToI, _) => false,
            _ => true,
        };
    });
    in_lanes
        && nodes <= TWO_LANE_NODES
        && (guarded.is_some() || straight_suffixes(&func.body)[0].is_some())
}

/// Most expression nodes of a predicate given a two-lane pass.
const TWO_LANE_NODES: usize = 400;

/// Whether `if c { a } else { b }` can run as [`Gen::select_return`]: each side is
/// assignments then a return, with at most [`BRANCHLESS_NODES`] expression nodes in
/// all and no calls (cheap to run both), and neither side writes a slot the other
/// reads or writes (so running both leaves each side's values as it would have).
///
/// [`Gen::select_return`]: super::emit::Gen::select_return
pub(super) fn branchless(a: &[Stmt], b: &[Stmt]) -> bool {
    fn side(st: &[Stmt], reads: &mut Vec<u16>, writes: &mut Vec<u16>, nodes: &mut usize) -> bool {
        let Some((Stmt::Return(r), sets)) = st.split_last() else {
            return false;
        };
        let mut cheap = true;
        let mut visit = |e: &Expr, reads: &mut Vec<u16>| {
            stpr_ir::visit_expr(e, &mut |n| {
                *nodes += 1;
                match n {
                    Expr::Local(l) => reads.push(*l),
                    Expr::Call(..) => cheap = false,
                    _ => {}
                }
            })
        };
        for s in sets {
            let Stmt::Set(slot, e) = s else {
                return false;
            };
            visit(e, reads);
            writes.push(*slot);
        }
        if let Ret::Value(es) = r {
            es.iter().for_each(|e| visit(e, reads));
        }
        cheap
    }
    let (mut ra, mut wa, mut rb, mut wb, mut nodes) = (vec![], vec![], vec![], vec![], 0);
    if !side(a, &mut ra, &mut wa, &mut nodes) || !side(b, &mut rb, &mut wb, &mut nodes) {
        return false;
    }
    let clash =
        |w: &[u16], r: &[u16], w2: &[u16]| w.iter().any(|s| r.contains(s) || w2.contains(s));
    nodes <= BRANCHLESS_NODES && !clash(&wa, &rb, &wb) && !clash(&wb, &ra, &wa)
}

/// Most expression nodes [`branchless`] runs on both sides of an `if`.
const BRANCHLESS_NODES: usize = 32;

/// Most expression nodes (a call counts [`CALL_NODES`]) that run on every point
/// after an early `return` of a value once its branch is gone: returns of errors are
/// rare, so what follows them runs anyway and costs nothing extra; a `return False`
/// outside a region's box may be taken by most points.
const SPECULATE_NODES: usize = 96;
const CALL_NODES: usize = 16;
/// Most early returns folded into selects in one run of straight code.
const MAX_EARLY_RETURNS: usize = 64;

/// `if c: return r` (nothing else on either side).
pub(super) fn early_return<'s>(a: &'s [Stmt], b: &[Stmt]) -> Option<&'s Ret> {
    match (a, b) {
        ([Stmt::Return(r)], []) => Some(r),
        _ => None,
    }
}

/// Expression nodes of `e`, calls weighted.
pub(super) fn cost(e: &Expr) -> usize {
    let mut n = 0;
    stpr_ir::visit_expr(e, &mut |x| {
        n += if matches!(x, Expr::Call(..)) {
            CALL_NODES
        } else {
            1
        }
    });
    n
}

pub(super) fn has_call(e: &Expr) -> bool {
    let mut seen = false;
    stpr_ir::visit_expr(e, &mut |x| seen |= matches!(x, Expr::Call(..)));
    seen
}

pub(super) fn ret_cost(r: &Ret) -> usize {
    match r {
        Ret::Value(es) => es.iter().map(cost).sum(),
        _ => 0,
    }
}

/// Cost of assignment-only sides `a` and `b` run both, or None when a side holds
/// anything else or a call, or the two cost over [`BRANCHLESS_NODES`].
pub(super) fn sets_cost(a: &[Stmt], b: &[Stmt]) -> Option<usize> {
    let mut n = 0;
    for st in a.iter().chain(b) {
        let Stmt::Set(_, e) = st else { return None };
        if has_call(e) {
            return None;
        }
        n += cost(e);
    }
    (n <= BRANCHLESS_NODES).then_some(n)
}

/// For each `i`, whether `body[i..]` can run as straight code that pushes its verdict
/// ([`Gen::straight_verdict`]), and what it costs (nodes, early returns): every path
/// ends in a `return` (no fall-through, no loop labels or exits), every `if` is an
/// early return, an assignment-only `if` or the final two-way return, and what would
/// run only because a branch is gone stays cheap. Sound because the IR's
/// expressions cannot trap: floats never do, ints have no division, the float-to-int
/// conversion saturates, and the math imports are pure. Computed from the end, with
/// no recursion (the IR is untrusted).
///
/// [`Gen::straight_verdict`]: super::emit::Gen::straight_verdict
pub(super) fn straight_suffixes(body: &[Stmt]) -> Vec<Option<(usize, usize)>> {
    let mut out = vec![None; body.len() + 1];
    for i in (0..body.len()).rev() {
        let rest = out[i + 1];
        out[i] = match &body[i] {
            Stmt::Return(r) => Some((ret_cost(r), 0)),
            Stmt::Set(_, e) => rest.map(|(n, k)| (n + cost(e), k)),
            Stmt::If(c, a, b) => {
                if let Some(r) = early_return(a, b) {
                    rest.filter(|&(n, k)| {
                        k < MAX_EARLY_RETURNS
                            && (matches!(r, Ret::Raise(_)) || n <= SPECULATE_NODES)
                    })
                    .map(|(n, k)| (n + cost(c) + ret_cost(r), k + 1))
                } else if let Some(m) = sets_cost(a, b) {
                    rest.map(|(n, k)| (n + m + cost(c), k))
                } else {
                    two_return_cost(a, b).map(|m| (m + cost(c), 0))
                }
            }
            Stmt::Block(_) | Stmt::Exit(_) => None,
        };
    }
    out
}

/// A body `front; if c: return r; else: rest` that ends in a fast path in front of
/// a costly rest (what `stpr_ir::guard` makes): the front and `if c: return r` as a
/// body of their own, ending in a return of the marker [`VERDICT_RUN_REST`], when it
/// all runs as straight code; and the rest. The front's error checks and early
/// returns then cost selects instead of branches, and one predictable branch skips
/// the rest on almost every point.
///
/// [`VERDICT_RUN_REST`]: super::VERDICT_RUN_REST
pub(super) fn guarded_split(body: &[Stmt]) -> Option<(Vec<Stmt>, &[Stmt])> {
    let (Stmt::If(c, fast, rest), front) = body.split_last()? else {
        return None;
    };
    let [Stmt::Return(r)] = fast.as_slice() else {
        return None;
    };
    // Nothing to gain where the front has no `if`, or where the whole body runs
    // straight already (a cheap two-way return).
    if rest.is_empty()
        || front.iter().all(|st| !matches!(st, Stmt::If(..)))
        || straight_suffixes(body)[0].is_some()
    {
        return None;
    }
    let mut straight = front.to_vec();
    straight.push(Stmt::If(c.clone(), vec![Stmt::Return(r.clone())], vec![]));
    straight.push(Stmt::Return(Ret::Value(vec![])));
    straight_suffixes(&straight)[0]?;
    Some((straight, rest))
}

/// Cost of `if c { sets; return } else { sets; return }` run both ways, when both
/// sides are that shape, call nothing and stay within [`BRANCHLESS_NODES`].
pub(super) fn two_return_cost(a: &[Stmt], b: &[Stmt]) -> Option<usize> {
    let (Some((Stmt::Return(ra), sa)), Some((Stmt::Return(rb), sb))) =
        (a.split_last(), b.split_last())
    else {
        return None;
    };
    let rets = [ra, rb]
        .iter()
        .all(|r| !matches!(r, Ret::Value(es) if es.iter().any(has_call)));
    let n = sets_cost(sa, sb)? + ret_cost(ra) + ret_cost(rb);
    (rets && n <= BRANCHLESS_NODES).then_some(n)
}
