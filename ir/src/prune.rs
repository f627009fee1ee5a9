//! Error checks that can never fire, removed before code generation.
//!
//! The lowering guards each operation Python could raise on (`math.sqrt` of a
//! negative, `math.exp` overflowing) with its own check, but LLM predicates mostly
//! take square roots of sums of squares and exponentials of negated distances, where
//! the check cannot fire. A forward pass learns signs of slots and removes an `if`
//! whose condition is false for every value the slot can hold, so the module runs
//! fewer operations per point and gives the same answers. Only the compiled module
//! changes; the interval evaluator and the reference evaluator see the IR as lowered.
//!
//! Facts are kept only for slots written by exactly one `Set` (and not parameters):
//! such a slot holds either that expression's value or, before the write or on a
//! path without it, the 0.0 every local starts from, and 0.0 has every fact below.

use crate::{BinOp, Expr, Fun, Func, Stmt, UnOp};

/// What is known of an f64 value; each fact also allows NaN.
#[derive(Clone, Copy, Default, PartialEq, Debug)]
struct Sign {
    /// `!(v < 0)`: v >= 0 (-0.0 included) or NaN.
    nonneg: bool,
    /// `!(v > 0)`.
    nonpos: bool,
    /// `!(v < 0 || v > 1)`.
    unit: bool,
}

const NONE: Sign = Sign {
    nonneg: false,
    nonpos: false,
    unit: false,
};
const NONNEG: Sign = Sign {
    nonneg: true,
    nonpos: false,
    unit: false,
};

/// Removes the `if`s of `f` whose condition is always false (see the module docs).
pub fn prune(f: &mut Func) {
    let mut writes = vec![0u32; f.locals.len()];
    count_writes(&f.body, &mut writes);
    let mut facts = Facts {
        signs: vec![None; f.locals.len()],
        single: writes
            .iter()
            .enumerate()
            .map(|(slot, &n)| n == 1 && slot >= f.params as usize)
            .collect(),
    };
    let body = std::mem::take(&mut f.body);
    f.body = facts.stmts(body);
}

fn count_writes(body: &[Stmt], writes: &mut [u32]) {
    for st in body {
        match st {
            Stmt::Set(slot, _) => {
                if let Some(w) = writes.get_mut(*slot as usize) {
                    *w = w.saturating_add(1);
                }
            }
            Stmt::If(_, a, b) => {
                count_writes(a, writes);
                count_writes(b, writes);
            }
            Stmt::Block(b) => count_writes(b, writes),
            Stmt::Exit(_) | Stmt::Return(_) => {}
        }
    }
}

struct Facts {
    /// The sign of each single-write slot once its write has been seen.
    signs: Vec<Option<Sign>>,
    single: Vec<bool>,
}

impl Facts {
    /// Statements in program order (a slot's write is met before the reads that can
    /// see it; reads met earlier see 0.0 or an unknown slot). Nesting is bounded by
    /// the validator's depth limit.
    fn stmts(&mut self, body: Vec<Stmt>) -> Vec<Stmt> {
        let mut out = Vec::with_capacity(body.len());
        for st in body {
            match st {
                Stmt::Set(slot, e) => {
                    if self.single.get(slot as usize) == Some(&true) {
                        self.signs[slot as usize] = Some(self.sign(&e));
                    }
                    out.push(Stmt::Set(slot, e));
                }
                Stmt::If(c, a, b) => {
                    if self.never(&c) {
                        out.extend(self.stmts(b));
                    } else {
                        let a = self.stmts(a);
                        let b = self.stmts(b);
                        out.push(Stmt::If(c, a, b));
                    }
                }
                Stmt::Block(b) => out.push(Stmt::Block(self.stmts(b))),
                other => out.push(other),
            }
        }
        out
    }

    fn sign(&self, e: &Expr) -> Sign {
        let both = |a: Sign, b: Sign| Sign {
            nonneg: a.nonneg && b.nonneg,
            nonpos: a.nonpos && b.nonpos,
            unit: a.unit && b.unit,
        };
        match e {
            Expr::F(v) => Sign {
                nonneg: *v >= 0.0,
                nonpos: *v <= 0.0,
                unit: (0.0..=1.0).contains(v),
            },
            Expr::Local(l) => self
                .signs
                .get(*l as usize)
                .copied()
                .flatten()
                .unwrap_or(NONE),
            Expr::Un(UnOp::FAbs | UnOp::FSqrt, _) => NONNEG,
            Expr::Un(UnOp::FNeg, a) => {
                let a = self.sign(a);
                Sign {
                    nonneg: a.nonpos,
                    nonpos: a.nonneg,
                    unit: false,
                }
            }
            Expr::Bin(BinOp::FMul, a, b) => {
                if matches!((&**a, &**b), (Expr::Local(p), Expr::Local(q)) if p == q) {
                    return NONNEG;
                }
                let (a, b) = (self.sign(a), self.sign(b));
                Sign {
                    nonneg: (a.nonneg && b.nonneg) || (a.nonpos && b.nonpos),
                    nonpos: (a.nonneg && b.nonpos) || (a.nonpos && b.nonneg),
                    unit: a.unit && b.unit,
                }
            }
            Expr::Bin(BinOp::FAdd, a, b) => {
                let (a, b) = (self.sign(a), self.sign(b));
                Sign {
                    unit: false,
                    ..both(a, b)
                }
            }
            Expr::Bin(BinOp::FSub, a, b) => {
                let (a, b) = (self.sign(a), self.sign(b));
                Sign {
                    nonneg: a.nonneg && b.nonpos,
                    nonpos: a.nonpos && b.nonneg,
                    unit: false,
                }
            }
            // Not division: a "nonneg" divisor may be -0.0, and 1 / -0.0 is -inf.
            e if e.squared().is_some() => NONNEG,
            Expr::Call(Fun::Exp, args) => Sign {
                nonneg: true,
                nonpos: false,
                unit: args.first().is_some_and(|a| self.sign(a).nonpos),
            },
            Expr::Call(Fun::Hypot | Fun::Norm2 | Fun::Norm3 | Fun::Norm4, _) => NONNEG,
            Expr::Select(_, a, b) => both(self.sign(a), self.sign(b)),
            _ => NONE,
        }
    }

    /// Whether the bool `c` is false for every value its slots can hold.
    fn never(&self, c: &Expr) -> bool {
        let below = |a: &Expr, v: f64, or_equal: bool| {
            self.sign(a).nonneg && (v < 0.0 || (v == 0.0 && !or_equal))
        };
        match c {
            // a < v (or a <= v) with a >= 0 or NaN and v below zero (or zero, strictly).
            Expr::Bin(BinOp::FLt, a, b) | Expr::Bin(BinOp::FGt, b, a) => {
                matches!(&**b, Expr::F(v) if below(a, *v, false))
            }
            Expr::Bin(BinOp::FLe, a, b) | Expr::Bin(BinOp::FGe, b, a) => {
                matches!(&**b, Expr::F(v) if below(a, *v, true))
            }
            Expr::Un(UnOp::FIsInf, a) => self.sign(a).unit,
            Expr::Bin(BinOp::BAnd, a, b) => self.never(a) || self.never(b),
            Expr::Bin(BinOp::BOr, a, b) => self.never(a) && self.never(b),
            Expr::B(false) => true,
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ErrKind, Ret, Ty};

    fn raise_if(c: Expr) -> Stmt {
        Stmt::If(
            c,
            vec![Stmt::Return(Ret::Raise(ErrKind::MathDomain))],
            vec![],
        )
    }
    fn bx(e: Expr) -> Box<Expr> {
        Box::new(e)
    }
    fn lt0(e: Expr) -> Expr {
        Expr::Bin(BinOp::FLt, bx(e), bx(Expr::F(0.0)))
    }
    fn checks(f: &Func) -> usize {
        f.body.iter().filter(|s| matches!(s, Stmt::If(..))).count()
    }
    fn func(body: Vec<Stmt>) -> Func {
        Func {
            params: 3,
            locals: vec![Ty::F64; 8],
            body,
        }
    }

    #[test]
    fn the_checks_of_a_distance_and_a_decay_go() {
        // d = sqrt((x-1)**2 + y*y); h = exp(-0.5 * d): neither check can fire.
        let sq = |e: Expr| Expr::Call(Fun::Pow, vec![e, Expr::F(2.0)]);
        let mut f = func(vec![
            Stmt::Set(
                3,
                Expr::Bin(BinOp::FSub, bx(Expr::Local(0)), bx(Expr::F(1.0))),
            ),
            Stmt::Set(
                4,
                Expr::Bin(BinOp::FMul, bx(Expr::Local(1)), bx(Expr::Local(1))),
            ),
            Stmt::Set(
                5,
                Expr::Bin(BinOp::FAdd, bx(sq(Expr::Local(3))), bx(Expr::Local(4))),
            ),
            raise_if(lt0(Expr::Local(5))),
            Stmt::Set(6, Expr::Un(UnOp::FSqrt, bx(Expr::Local(5)))),
            Stmt::Set(
                7,
                Expr::Call(
                    Fun::Exp,
                    vec![Expr::Bin(
                        BinOp::FMul,
                        bx(Expr::F(-0.5)),
                        bx(Expr::Local(6)),
                    )],
                ),
            ),
            raise_if(Expr::Bin(
                BinOp::BAnd,
                bx(Expr::Un(UnOp::FIsInf, bx(Expr::Local(7)))),
                bx(Expr::Un(UnOp::FIsFinite, bx(Expr::Local(6)))),
            )),
            Stmt::Return(Ret::Value(vec![Expr::Bin(
                BinOp::FGt,
                bx(Expr::Local(7)),
                bx(Expr::F(0.5)),
            )])),
        ]);
        prune(&mut f);
        assert_eq!(checks(&f), 0, "{:#?}", f.body);
    }

    #[test]
    fn checks_that_can_fire_stay() {
        let sub = |a: Expr, b: Expr| Expr::Bin(BinOp::FSub, bx(a), bx(b));
        let div = |a: Expr, b: Expr| Expr::Bin(BinOp::FDiv, bx(a), bx(b));
        let exp = |a: Expr| Expr::Call(Fun::Exp, vec![a]);
        for (what, body) in [
            // sqrt(x - 1): x may be below 1.
            (
                "a difference",
                vec![raise_if(lt0(sub(Expr::Local(0), Expr::F(1.0))))],
            ),
            // 1 / -|y|: the sign of a quotient is not tracked (a divisor known to be
            // >= 0 may be -0.0, and 1 / -0.0 is -inf).
            (
                "a quotient",
                vec![
                    Stmt::Set(
                        3,
                        Expr::Un(UnOp::FNeg, bx(Expr::Un(UnOp::FAbs, bx(Expr::Local(1))))),
                    ),
                    raise_if(lt0(div(Expr::F(1.0), Expr::Local(3)))),
                ],
            ),
            // exp(x) overflows for x > 709.
            (
                "an exponential of anything",
                vec![raise_if(Expr::Un(UnOp::FIsInf, bx(exp(Expr::Local(0)))))],
            ),
            // A parameter's sign is unknown.
            ("a parameter", vec![raise_if(lt0(Expr::Local(2)))]),
            // A slot written twice may hold either value.
            (
                "a slot written twice",
                vec![
                    Stmt::Set(3, Expr::Un(UnOp::FAbs, bx(Expr::Local(0)))),
                    Stmt::Set(3, Expr::Local(1)),
                    raise_if(lt0(Expr::Local(3))),
                ],
            ),
            // A square root is >= 0, but -1e-300 < it is not decided by sign.
            (
                "a positive bound",
                vec![raise_if(Expr::Bin(
                    BinOp::FLt,
                    bx(Expr::Un(UnOp::FSqrt, bx(Expr::Local(0)))),
                    bx(Expr::F(0.5)),
                ))],
            ),
        ] {
            let mut body = body;
            body.push(Stmt::Return(Ret::Value(vec![Expr::B(true)])));
            let mut f = func(body);
            let before = checks(&f);
            prune(&mut f);
            assert_eq!(checks(&f), before, "{what}");
        }
    }
}
