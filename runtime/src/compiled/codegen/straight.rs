//! Straight code: statements that [`straight_suffixes`] accepts run without a branch,
//! each early return's verdict pushed and the first that applies picked by a
//! `select` (a `bitselect` in two lanes), assignments under a condition made selects.
//!
//! [`straight_suffixes`]: super::analysis::straight_suffixes

use stpr_ir::{Expr, Ret, Stmt};
use wasm_encoder::{InstructionSink, ValType};

use super::analysis::{branchless, early_return};
use super::emit::Gen;
use super::ops::splat;
use super::{Lanes, VERDICT_INT_OVERFLOW, VERDICT_NOT_BOOL, VERDICT_RAISED, VERDICT_RUN_REST};

impl Gen<'_> {
    /// Pushes the verdict of `body` (which [`straight_suffixes`] accepted) without a
    /// branch: each early `if c: return r` pushes r's verdict and keeps `c`, the rest
    /// runs as if it had not returned, and one `select` per early return, innermost
    /// first, picks the first that applies (so the first in program order wins, as it
    /// would have). Assignments under a condition become `slot = select(new, old, c)`.
    /// Nothing here can trap (the IR's expressions cannot; see `straight_suffixes`),
    /// so running what the branches would have skipped changes no answer.
    ///
    /// [`straight_suffixes`]: super::analysis::straight_suffixes
    pub(super) fn straight_verdict(&mut self, s: &mut InstructionSink, body: &[Stmt]) {
        let mut pending = Vec::new();
        for st in body {
            match st {
                Stmt::Set(slot, e) => {
                    self.expr(s, e);
                    s.local_set(self.base + *slot as u32);
                }
                Stmt::If(c, a, b) => {
                    if let Some(r) = early_return(a, b) {
                        let t = self.condition(s, c);
                        self.verdict(s, r);
                        pending.push(t);
                        continue;
                    }
                    if a.iter().chain(b).all(|st| matches!(st, Stmt::Set(..))) {
                        let t = self.condition(s, c);
                        self.select_sets(s, a, b, t);
                        continue;
                    }
                    // The two-way return that ends the body.
                    if branchless(a, b) {
                        self.branchless_verdict(s, c, a, b);
                    } else {
                        let t = self.condition(s, c);
                        let (a, ra) = a.split_at(a.len() - 1);
                        let (b, rb) = b.split_at(b.len() - 1);
                        self.select_sets(s, a, b, t);
                        for r in [&ra[0], &rb[0]] {
                            if let Stmt::Return(r) = r {
                                self.verdict(s, r);
                            }
                        }
                        s.local_get(t);
                        self.pick(s);
                    }
                    break;
                }
                Stmt::Return(r) => {
                    self.verdict(s, r);
                    break;
                }
                // Refused by straight_suffixes.
                Stmt::Block(_) | Stmt::Exit(_) => {
                    self.code(s, VERDICT_RAISED);
                    break;
                }
            }
        }
        for t in pending.into_iter().rev() {
            s.local_get(t);
            self.pick(s);
        }
    }

    /// `c` into a fresh bool local (a lane mask in two lanes).
    fn condition(&mut self, s: &mut InstructionSink, c: &Expr) -> u32 {
        let t = self.scratch(self.bool_type());
        self.expr(s, c);
        s.local_set(t);
        t
    }

    /// `if t { a } else { b }` for assignment-only sides, as selects: a's slots take
    /// their new value when `t`, b's when not. Each side reads what it would have read:
    /// when `t` holds, b's selects keep a's values; when not, a's kept the old ones.
    fn select_sets(&mut self, s: &mut InstructionSink, a: &[Stmt], b: &[Stmt], t: u32) {
        for (side, taken) in [(a, true), (b, false)] {
            for st in side {
                if let Stmt::Set(slot, e) = st {
                    let slot = self.base + *slot as u32;
                    if taken {
                        self.expr(s, e);
                        s.local_get(slot);
                    } else {
                        s.local_get(slot);
                        self.expr(s, e);
                    }
                    s.local_get(t);
                    self.pick(s);
                    s.local_set(slot);
                }
            }
        }
    }

    /// `if c { sets; return va } else { sets; return vb }` without a branch: both
    /// sides' assignments (pure, cheap, on disjoint slots: see [`branchless`]), then
    /// the verdict `select(va, vb, c)`. A branch on a point's answer is mispredicted
    /// about as often as the answer changes; this costs a few operations instead.
    pub(super) fn select_return(
        &mut self,
        s: &mut InstructionSink,
        c: &Expr,
        a: &[Stmt],
        b: &[Stmt],
    ) {
        self.branchless_verdict(s, c, a, b);
        s.br(self.labels.len() as u32);
    }

    /// [`Gen::select_return`]'s verdict, pushed.
    fn branchless_verdict(&mut self, s: &mut InstructionSink, c: &Expr, a: &[Stmt], b: &[Stmt]) {
        let t = self.condition(s, c);
        for st in a.iter().chain(b) {
            if let Stmt::Set(slot, e) = st {
                self.expr(s, e);
                s.local_set(self.base + *slot as u32);
            }
        }
        for side in [a, b] {
            if let Some(Stmt::Return(r)) = side.last() {
                self.verdict(s, r);
            }
        }
        s.local_get(t);
        self.pick(s);
    }

    /// Pushes the predicate's verdict code for `r` (no branch).
    pub(super) fn verdict(&mut self, s: &mut InstructionSink, r: &Ret) {
        match r {
            // The marker `guarded_split` puts where a guarded rest runs (never in IR
            // that passed validation: a predicate's return holds one value).
            Ret::Value(es) if es.is_empty() => self.code(s, VERDICT_RUN_REST),
            // true (1) is Forbidden, false (0) Allowed: the verdict codes.
            Ret::Value(es) => {
                self.expr(s, &es[0]);
                if self.lanes == Lanes::Two {
                    // All ones (true) is -1: negated, the code 1.
                    s.i64x2_neg();
                }
            }
            Ret::NotBool => self.code(s, VERDICT_NOT_BOOL),
            Ret::Raise(stpr_ir::ErrKind::IntOverflow) => self.code(s, VERDICT_INT_OVERFLOW),
            Ret::Raise(_) => self.code(s, VERDICT_RAISED),
        }
    }

    /// Pushes a verdict code: an i32, or in two lanes an i64 per lane.
    pub(super) fn code(&self, s: &mut InstructionSink, code: i32) {
        match self.lanes {
            Lanes::One => s.i32_const(code),
            Lanes::Two => s.v128_const(splat(code as i64 as u64)),
        };
    }

    /// `select` of the two values under the condition on the stack (a bool, or in
    /// two lanes a lane mask: then `bitselect`, which picks per lane).
    pub(super) fn pick(&self, s: &mut InstructionSink) {
        match self.lanes {
            Lanes::One => s.select(),
            Lanes::Two => s.v128_bitselect(),
        };
    }

    fn bool_type(&self) -> ValType {
        match self.lanes {
            Lanes::One => ValType::I32,
            Lanes::Two => ValType::V128,
        }
    }
}
