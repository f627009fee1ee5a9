//! [`Gen`], the statement emitter: a function's body (the bounding box's), and `eval`,
//! the loop over the points with the predicate inlined and its two-lane pass; the
//! statements that keep their branches, `return`s and loop exits.

use stpr_ir::{Fun, Func, Ret, Stmt, Ty};
use wasm_encoder::{BlockType, Function, InstructionSink, MemArg, ValType};

use super::analysis::{branchless, guarded_split, straight_suffixes};
use super::ops::{lane_bytes, splat, DropNothing};
use super::{val_type, Kind, Label, Lanes, VERDICT_NOT_BOOL, VERDICT_RAISED, VERDICT_RUN_REST};

/// One function's code as it is emitted: where the IR's slots live, the labels around
/// the current statement, and the scratch locals it took.
pub(super) struct Gen<'a> {
    pub(super) funs: &'a [Fun],
    pub(super) kind: Kind,
    pub(super) lanes: Lanes,
    /// Wasm local of IR slot 0 (the bbox function has its `out` pointer first).
    pub(super) base: u32,
    pub(super) labels: Vec<Label>,
    /// Scratch locals appended after the IR's, by type.
    pub(super) scratch: Vec<ValType>,
    pub(super) first_scratch: u32,
}

impl<'a> Gen<'a> {
    pub(super) fn function(func: &Func, funs: &'a [Fun], kind: Kind) -> Function {
        let base = if kind == Kind::BBox { 1 } else { 0 };
        let n_locals = base + func.locals.len() as u32;
        let mut g = Gen {
            funs,
            kind,
            lanes: Lanes::One,
            base,
            labels: Vec::new(),
            scratch: Vec::new(),
            first_scratch: n_locals,
        };
        // Generate into a buffer first: scratch locals are only known afterwards.
        let mut body = Function::new([]);
        {
            let mut s = body.instructions();
            g.stmts(&mut s, &func.body);
            s.i32_const(if kind == Kind::Predicate {
                VERDICT_NOT_BOOL
            } else {
                VERDICT_RAISED
            });
        }
        let declared: Vec<ValType> = func.locals[func.params as usize..]
            .iter()
            .map(|t| val_type(*t))
            .chain(g.scratch.iter().copied())
            .collect();
        let mut f = Function::new_with_locals_types(declared);
        f.raw(body.into_raw_body().into_iter().skip(1));
        f.instructions().end();
        f
    }

    /// `eval(points, n, out) -> errors`: the predicate inlined in the loop over the
    /// points (no call per point), its verdict byte written per point, the errors
    /// (verdicts >= 2) counted. Every IR local is reset per point, so no value can
    /// pass from one point to the next (Cranelift drops the resets it can prove dead).
    ///
    /// With `pairs` (a predicate [`pairable`] accepts), the loop also has a two-lane
    /// pass: while two or more points are left, one iteration answers two of them with
    /// the same operations on `v128` lanes (the same bits per lane: IEEE operations
    /// are exact per lane). One loop either way, and each iteration runs each
    /// operator at most once, so the fuel bound per point still holds.
    ///
    /// [`pairable`]: super::pairable
    pub(super) fn eval(func: &Func, funs: &'a [Fun], pairs: bool) -> Function {
        let (points, n, out, i, errs, addr) = (0, 1, 2, 3, 4, 5);
        let base = 6;
        let mut g = Gen {
            funs,
            kind: Kind::Predicate,
            lanes: Lanes::One,
            base,
            labels: Vec::new(),
            scratch: Vec::new(),
            first_scratch: base + func.locals.len() as u32,
        };
        let mem = |offset: u64, align: u32| MemArg {
            offset,
            align,
            memory_index: 0,
        };
        let point_address = |s: &mut InstructionSink| {
            s.local_get(points)
                .local_get(i)
                .i32_const(24)
                .i32_mul()
                .i32_add()
                .local_set(addr);
        };
        let mut body = Function::new([]);
        {
            let mut s = body.instructions();
            s.block(BlockType::Empty).loop_(BlockType::Empty);
            s.local_get(i).local_get(n).i32_ge_u().br_if(1);
            if pairs {
                s.local_get(n)
                    .local_get(i)
                    .i32_sub()
                    .i32_const(2)
                    .i32_ge_u();
                s.if_(BlockType::Empty);
                g.lanes = Lanes::Two;
                g.base = g.first_scratch + g.scratch.len() as u32;
                for _ in &func.locals {
                    g.scratch(ValType::V128);
                }
                point_address(&mut s);
                // The two points' 48 bytes as three v128 (x0 y0, z0 x1, y1 z1), then
                // each coordinate's two lanes picked out of two of them.
                let thirds = [(); 3].map(|_| g.scratch(ValType::V128));
                for (k, v) in thirds.iter().enumerate() {
                    s.local_get(addr)
                        .v128_load(mem(16 * k as u64, 3))
                        .local_set(*v);
                }
                let [ab, cd, ef] = thirds;
                for (slot, a, b, halves) in [
                    (0, ab, cd, lane_bytes(0, 24)),
                    (1, ab, ef, lane_bytes(8, 16)),
                    (2, cd, ef, lane_bytes(0, 24)),
                ] {
                    s.local_get(a)
                        .local_get(b)
                        .i8x16_shuffle(halves)
                        .local_set(g.base + slot);
                }
                for slot in func.params as u32..func.locals.len() as u32 {
                    s.v128_const(0).local_set(g.base + slot);
                }
                // A guarded predicate runs its front here; where a lane needs the
                // rest, the iteration goes on to the one-point pass for its first
                // point (each operator still runs at most once an iteration).
                let guarded = guarded_split(&func.body);
                match &guarded {
                    Some((front, _)) => g.straight_verdict(&mut s, front),
                    None => g.straight_verdict(&mut s, &func.body),
                }
                let codes = g.scratch(ValType::V128);
                s.local_set(codes);
                if guarded.is_some() {
                    s.local_get(codes)
                        .v128_const(splat(VERDICT_RUN_REST as i64 as u64))
                        .i64x2_eq()
                        .v128_any_true()
                        .i32_eqz()
                        .if_(BlockType::Empty);
                }
                s.local_get(out).local_get(i).i32_add().local_set(addr);
                for lane in 0..2u8 {
                    s.local_get(addr)
                        .local_get(codes)
                        .i64x2_extract_lane(lane)
                        .i32_wrap_i64()
                        .i32_store8(mem(lane as u64, 0));
                    s.local_get(errs)
                        .local_get(codes)
                        .i64x2_extract_lane(lane)
                        .i64_const(VERDICT_RAISED as i64)
                        .i64_ge_u()
                        .i32_add()
                        .local_set(errs);
                }
                let to_loop = if guarded.is_some() { 2 } else { 1 };
                s.local_get(i)
                    .i32_const(2)
                    .i32_add()
                    .local_set(i)
                    .br(to_loop);
                if guarded.is_some() {
                    s.end();
                }
                s.end();
                g.lanes = Lanes::One;
                g.base = base;
            }
            point_address(&mut s);
            for (k, slot) in (0..3u32).zip(base..) {
                s.local_get(addr)
                    .f64_load(mem(8 * k as u64, 3))
                    .local_set(slot);
            }
            for (slot, t) in (base..).zip(&func.locals).skip(func.params as usize) {
                match t {
                    Ty::F64 => s.f64_const(0f64.into()),
                    Ty::I64 => s.i64_const(0),
                    Ty::Bool => s.i32_const(0),
                };
                s.local_set(slot);
            }
            // The verdict: a `return` in the body is a branch out of this block.
            s.local_get(out).local_get(i).i32_add();
            s.block(BlockType::Result(ValType::I32));
            g.stmts(&mut s, &func.body);
            s.i32_const(VERDICT_NOT_BOOL);
            s.end();
            s.local_tee(addr).i32_store8(mem(0, 0));
            s.local_get(errs)
                .local_get(addr)
                .i32_const(VERDICT_RAISED)
                .i32_ge_u()
                .i32_add()
                .local_set(errs);
            s.local_get(i).i32_const(1).i32_add().local_set(i).br(0);
            s.end().end();
            s.local_get(errs);
        }
        let declared: Vec<ValType> = [ValType::I32; 3]
            .into_iter()
            .chain(func.locals.iter().map(|t| val_type(*t)))
            .chain(g.scratch.iter().copied())
            .collect();
        let mut f = Function::new_with_locals_types(declared);
        f.raw(body.into_raw_body().into_iter().skip(1));
        f.instructions().end();
        f
    }

    pub(super) fn scratch(&mut self, t: ValType) -> u32 {
        self.scratch.push(t);
        self.first_scratch + self.scratch.len() as u32 - 1
    }

    fn stmts(&mut self, s: &mut InstructionSink, body: &[Stmt]) {
        if self.kind == Kind::Predicate {
            if let Some((front, rest)) = guarded_split(body) {
                // The front as straight code; its verdict leaves the per-point block
                // unless it is the marker, and then the rest runs, with branches.
                self.straight_verdict(s, &front);
                let t = self.scratch(ValType::I32);
                s.local_tee(t).i32_const(VERDICT_RUN_REST).i32_ne();
                s.if_(BlockType::Empty);
                self.labels.push(Label::If);
                s.local_get(t).br(self.labels.len() as u32);
                self.labels.pop();
                s.end();
                self.stmts(s, rest);
                return;
            }
        }
        // The predicate's statements from `cut` on run without branches (see
        // `straight_suffixes`): every path there returns, so the verdict they push
        // leaves the per-point block.
        // Only worth it where an `if` is left to remove (the last one bounds the search:
        // the IR is untrusted, so no rescan of the rest per statement).
        let last_if = body.iter().rposition(|st| matches!(st, Stmt::If(..)));
        let cut = match last_if {
            Some(last) if self.kind == Kind::Predicate => {
                let straight = straight_suffixes(body);
                (0..=last)
                    .find(|&i| straight[i].is_some())
                    .unwrap_or(body.len())
            }
            _ => body.len(),
        };
        for st in &body[..cut] {
            match st {
                Stmt::Set(slot, e) => {
                    self.expr(s, e);
                    s.local_set(self.base + *slot as u32);
                }
                Stmt::If(c, a, b) if self.kind == Kind::Predicate && branchless(a, b) => {
                    self.select_return(s, c, a, b);
                }
                Stmt::If(c, a, b) => {
                    self.expr(s, c);
                    s.if_(BlockType::Empty);
                    self.labels.push(Label::If);
                    self.stmts(s, a);
                    if !b.is_empty() {
                        s.else_();
                        self.stmts(s, b);
                    }
                    self.labels.pop();
                    s.end();
                }
                Stmt::Block(b) => {
                    s.block(BlockType::Empty);
                    self.labels.push(Label::Block);
                    self.stmts(s, b);
                    self.labels.pop();
                    s.end();
                }
                Stmt::Exit(n) => s.br(self.exit_depth(*n)).drop_nothing(),
                Stmt::Return(r) => self.ret(s, r),
            }
        }
        if cut < body.len() {
            self.straight_verdict(s, &body[cut..]);
            s.br(self.labels.len() as u32);
        }
    }

    /// Wasm branch depth of the n-th enclosing IR block (ifs are labels too in Wasm).
    fn exit_depth(&self, n: u32) -> u32 {
        let mut seen = 0;
        for (depth, l) in self.labels.iter().rev().enumerate() {
            if *l == Label::Block {
                if seen == n {
                    return depth as u32;
                }
                seen += 1;
            }
        }
        0 // unreachable for validated IR
    }

    fn ret(&mut self, s: &mut InstructionSink, r: &Ret) {
        match (r, self.kind) {
            (_, Kind::Predicate) => self.verdict(s, r),
            (Ret::Value(es), Kind::BBox) => {
                for (i, e) in es.iter().enumerate() {
                    s.local_get(0);
                    self.expr(s, e);
                    s.f64_store(MemArg {
                        offset: 8 * i as u64,
                        align: 3,
                        memory_index: 0,
                    });
                }
                s.i32_const(1);
            }
            (Ret::NotBool, Kind::BBox) => {
                s.i32_const(VERDICT_NOT_BOOL);
            }
            (Ret::Raise(_), Kind::BBox) => {
                s.i32_const(VERDICT_RAISED);
            }
        }
        match self.kind {
            // Out of the per-point block around the inlined predicate (see `eval`).
            Kind::Predicate => s.br(self.labels.len() as u32),
            Kind::BBox => s.return_(),
        };
    }
}
