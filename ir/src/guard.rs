//! Fast paths proved by the interval semantics.
//!
//! LLM predicates often end in work that depends on the point through one float: the
//! paper's fireplace sums three squares into `s` and then takes `sqrt(s)`, an `exp`
//! and two comparisons of `s` alone. On the line of values `s` can take, that rest of
//! the predicate answers one way on long ranges (True up to about 35.9, False beyond)
//! and the answer changes in between. [`add_fast_path`] finds such a rest, finds the
//! ranges by probing it, proves each range with [`crate::interval`] (the rest, run on
//! the whole range as an interval, must return the range's answer at every point, no
//! error possible), and puts in front of the rest a test of `s` against the proved
//! ranges that returns their answer. Points in the thin gaps between ranges, at
//! infinities or NaN run the rest as before, so every point gets the same verdict as
//! without the fast path (the rest is pure: skipping it skips nothing observable). What
//! is saved is the rest's cost: the fireplace's `sqrt` and `exp` on almost every point.
//!
//! The probes and the bisections only decide where to look; soundness rests on the
//! interval evaluation alone, the same one certified planning trusts.

use std::collections::BTreeSet;

use crate::interval::{BoxVerdict, Prepared};
use crate::{eval, BinOp, Expr, Fun, Func, Module, Slot, Stmt, Ty};

/// Most proved ranges a fast path tests.
const MAX_PIECES: usize = 6;
/// Most expression nodes of the rest: probing runs it a few hundred times.
const MAX_REST_NODES: usize = 400;
/// Most changes of answer between probes that are looked into.
const MAX_CHANGES: usize = 8;
/// Candidate starting statements tried, earliest first.
const MAX_TRIES: usize = 3;
/// Probes spread evenly over the ordered floats (about 32 binades apart): enough to
/// bracket the few changes of answer of a monotone rest; a rest with more changes
/// between two probes fails its proof and gets no fast path.
const PROBES: i64 = 64;
/// Ulps given up at each end of a range, tried in turn until its proof holds.
const MARGINS: [i64; 6] = [0, 4, 32, 256, 4096, 1 << 20];

/// A range `[lo, hi]` of `u` on which the rest returns `forbidden` at every point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    pub lo: f64,
    pub hi: f64,
    pub forbidden: bool,
}

/// What [`add_fast_path`] did: the statement the rest starts at, the slot it depends
/// on, and the ranges it proved.
#[derive(Clone, Debug, PartialEq)]
pub struct FastPath {
    pub start: usize,
    pub slot: Slot,
    pub pieces: Vec<Piece>,
}

/// Puts a proved fast path in front of the predicate's rest where one is found (see
/// the module docs); `None` leaves `func` as it was.
pub fn add_fast_path(func: &mut Func) -> Option<FastPath> {
    let found = find(func)?;
    let rest = func.body.split_off(found.start);
    let u = Expr::Local(found.slot);
    let in_piece = |p: &Piece| {
        let ge = Expr::Bin(BinOp::FLe, Box::new(Expr::F(p.lo)), Box::new(u.clone()));
        let le = Expr::Bin(BinOp::FLe, Box::new(u.clone()), Box::new(Expr::F(p.hi)));
        Expr::Bin(BinOp::BAnd, Box::new(ge), Box::new(le))
    };
    let any = |ps: &mut dyn Iterator<Item = &Piece>| {
        ps.map(in_piece)
            .reduce(|a, b| Expr::Bin(BinOp::BOr, Box::new(a), Box::new(b)))
            .unwrap_or(Expr::B(false))
    };
    let fast = any(&mut found.pieces.iter());
    let answer = if found.pieces.iter().all(|p| p.forbidden) {
        Expr::B(true)
    } else {
        any(&mut found.pieces.iter().filter(|p| p.forbidden))
    };
    func.body.push(Stmt::If(
        fast,
        vec![Stmt::Return(crate::Ret::Value(vec![answer]))],
        rest,
    ));
    Some(found)
}

/// The earliest rest worth a fast path whose ranges can be proved.
fn find(func: &Func) -> Option<FastPath> {
    let mut tries = 0;
    for (start, one) in single_live_in(&func.body).into_iter().enumerate() {
        let Some(slot) = one else { continue };
        if func.locals.get(slot as usize) != Some(&Ty::F64) || !worth_it(&func.body[start..]) {
            continue;
        }
        let rest = Rest::new(func, start, slot);
        if let Some(pieces) = rest.pieces() {
            return Some(FastPath {
                start,
                slot,
                pieces,
            });
        }
        tries += 1;
        if tries == MAX_TRIES {
            break;
        }
    }
    None
}

/// For each `i` whose rest `body[i..]` has at most [`MAX_REST_NODES`] expression
/// nodes, the slot the rest may read before writing it, when there is exactly one.
fn single_live_in(body: &[Stmt]) -> Vec<Option<Slot>> {
    let mut out = vec![None; body.len()];
    let (mut live, mut nodes) = (BTreeSet::new(), 0);
    for i in (0..body.len()).rev() {
        crate::visit_stmts(&body[i..=i], &mut |_| nodes += 1);
        if nodes > MAX_REST_NODES {
            break;
        }
        live = live_before(&body[i..=i], live, &mut Vec::new());
        if live.len() == 1 {
            out[i] = live.first().copied();
        }
    }
    out
}

/// The slots `stmts` may read before writing them, given those live after them;
/// `blocks` holds what is live after each enclosing block (where an exit goes).
fn live_before(
    stmts: &[Stmt],
    after: BTreeSet<Slot>,
    blocks: &mut Vec<BTreeSet<Slot>>,
) -> BTreeSet<Slot> {
    let reads = |e: &Expr, set: &mut BTreeSet<Slot>| {
        crate::visit_expr(e, &mut |n| {
            if let Expr::Local(l) = n {
                set.insert(*l);
            }
        })
    };
    let mut live = after;
    for s in stmts.iter().rev() {
        live = match s {
            Stmt::Set(slot, e) => {
                live.remove(slot);
                reads(e, &mut live);
                live
            }
            Stmt::If(c, a, b) => {
                let mut both = live_before(a, live.clone(), blocks);
                both.extend(live_before(b, live, blocks));
                reads(c, &mut both);
                both
            }
            Stmt::Block(b) => {
                blocks.push(live.clone());
                let inside = live_before(b, live, blocks);
                blocks.pop();
                inside
            }
            // An exit out of the rest (never in the IR the lowering makes) may read
            // anything: two slots no statement writes stand for that.
            Stmt::Exit(n) => match blocks.len().checked_sub(*n as usize + 1) {
                Some(k) => blocks[k].clone(),
                None => BTreeSet::from([Slot::MAX - 1, Slot::MAX]),
            },
            Stmt::Return(r) => {
                let mut set = BTreeSet::new();
                if let crate::Ret::Value(es) = r {
                    es.iter().for_each(|e| reads(e, &mut set));
                }
                set
            }
        };
    }
    live
}

/// Whether the rest calls something costly (a square, `pow(v, 2.0)`, is a multiply).
fn worth_it(rest: &[Stmt]) -> bool {
    let mut costly = false;
    crate::visit_stmts(rest, &mut |e| {
        if let Expr::Call(f, _) = e {
            let int_check = matches!(f, Fun::IAddOv | Fun::ISubOv | Fun::IMulOv | Fun::IDivOv);
            costly |= e.squared().is_none() && !int_check;
        }
    });
    costly
}

/// The verdict of `func.body[start..]` run with `slot` holding `u` (for checking a
/// fast path against the rest it guards).
pub fn rest_verdict(func: &Func, start: usize, slot: Slot, u: f64) -> eval::EvalVerdict {
    eval::eval_predicate(&Rest::new(func, start, slot).module, u, 0.0, 0.0)
}

/// The rest as a predicate of its own: `u` arrives as `x`.
struct Rest {
    module: Module,
    boxes: Prepared,
}

/// What a point does, as the verdict code (0 False, 1 True, 2 raised, 3 not a bool).
type Outcome = u8;

impl Rest {
    fn new(func: &Func, start: usize, slot: Slot) -> Rest {
        let mut body = vec![Stmt::Set(slot, Expr::Local(0))];
        body.extend_from_slice(&func.body[start..]);
        let predicate = Func {
            params: func.params,
            locals: func.locals.clone(),
            body,
        };
        let module = Module {
            object: String::new(),
            predicate,
            bbox: None,
        };
        Rest {
            boxes: Prepared::new(module.clone()),
            module,
        }
    }

    fn at(&self, k: i64) -> Outcome {
        eval::eval_predicate(&self.module, unkey(k), 0.0, 0.0).code()
    }

    /// Whether the rest returns `forbidden` on every point of `[unkey(a), unkey(b)]`.
    fn proves(&self, a: i64, b: i64, forbidden: bool) -> bool {
        let want = if forbidden {
            BoxVerdict::Forbidden
        } else {
            BoxVerdict::Allowed
        };
        a <= b
            && self
                .boxes
                .eval_bounds([unkey(a), unkey(b), 0.0, 0.0, 0.0, 0.0])
                == want
    }

    /// The proved ranges, when every probe that returned a bool lies in one.
    fn pieces(&self) -> Option<Vec<Piece>> {
        let (first, last) = (key(-f64::MAX), key(f64::MAX));
        let span = last as i128 - first as i128;
        let probes: Vec<(i64, Outcome)> = (0..=PROBES)
            .map(|j| {
                let k = (first as i128 + span * j as i128 / PROBES as i128) as i64;
                (k, self.at(k))
            })
            .collect();
        // Few changes or none: each costs a bisection (64 runs of the rest).
        if probes.windows(2).filter(|w| w[0].1 != w[1].1).count() > MAX_CHANGES {
            return None;
        }
        // Runs of one outcome between the changes the probes bracket.
        let mut runs: Vec<(i64, i64, Outcome)> = vec![(first, first, probes[0].1)];
        for w in probes.windows(2) {
            let ((a, oa), (b, ob)) = (w[0], w[1]);
            let cut = if oa == ob { b } else { self.change(a, b, oa) };
            runs.last_mut().unwrap().1 = cut;
            if oa != ob {
                runs.push((cut + 1, b, ob));
            }
        }
        let mut pieces = Vec::new();
        for (a, b, o) in runs {
            if o > 1 {
                continue;
            }
            let forbidden = o == 1;
            let proves = |m_lo: i64, m_hi: i64| self.proves(a + m_lo, b - m_hi, forbidden);
            // One margin for both ends first, then each end as close as it proves.
            let m = *MARGINS.iter().find(|&&m| proves(m, m))?;
            let m_lo = *MARGINS.iter().find(|&&k| k >= m || proves(k, m)).unwrap();
            let m_hi = *MARGINS
                .iter()
                .find(|&&k| k >= m || proves(m_lo, k))
                .unwrap();
            if pieces.len() == MAX_PIECES {
                return None;
            }
            pieces.push(Piece {
                lo: unkey(a + m_lo),
                hi: unkey(b - m_hi),
                forbidden,
            });
        }
        (!pieces.is_empty()).then_some(pieces)
    }

    /// The last key from `a` with outcome `oa` before `b` (whose outcome differs), by
    /// bisection: one change between them if there are several.
    fn change(&self, mut a: i64, mut b: i64, oa: Outcome) -> i64 {
        while b - a > 1 {
            let m = a + (b - a) / 2;
            if self.at(m) == oa {
                a = m;
            } else {
                b = m;
            }
        }
        a
    }
}

/// The floats in order as integers (both zeros are 0).
fn key(v: f64) -> i64 {
    let b = v.to_bits();
    if b >> 63 == 0 {
        b as i64
    } else {
        -((b & !(1 << 63)) as i64)
    }
}

fn unkey(k: i64) -> f64 {
    if k >= 0 {
        f64::from_bits(k as u64)
    } else {
        -f64::from_bits(k.unsigned_abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_order_the_floats() {
        let vs = [
            -f64::MAX,
            -1.5,
            -f64::MIN_POSITIVE,
            -5e-324,
            0.0,
            5e-324,
            1.0,
            f64::MAX,
        ];
        for w in vs.windows(2) {
            assert!(key(w[0]) < key(w[1]), "{w:?}");
        }
        for v in vs {
            assert_eq!(unkey(key(v)).to_bits(), v.to_bits());
        }
        assert_eq!(key(-0.0), 0);
        assert_eq!(key(1.0) + 1, key(1.0f64.next_up()));
        assert_eq!(key(-1.0) + 1, key((-1.0f64).next_up()));
    }
}
