//! stpr-ir → one WebAssembly module per predicate.
//!
//! Layout: imports only the `math` functions the IR calls (host-defined, see
//! [`super::define_math`]) except `exp`, which is emitted inline (the operations of
//! `stpr_ir::exp`, one for one, with its table at [`EXP_TABLE_OFFSET`]); one memory of
//! [`MEMORY_PAGES`] pages, exported as `memory`, holding the points at
//! [`POINTS_OFFSET`] and the verdicts at [`VERDICTS_OFFSET`]; exports
//! `eval(points, n, out) -> errors` (one verdict byte per point, the guest's codes) and
//! `bbox(out) -> status` (0 none, 1 six f64 written at `out`, 2 raised).

use stpr_ir::exp as E;
use stpr_ir::{BinOp, Expr, Fun, Func, Module, Ret, Stmt, Ty, UnOp};
use wasm_encoder::{
    BlockType, CodeSection, ConstExpr, DataSection, ExportKind, ExportSection, Function,
    FunctionSection, ImportSection, InstructionSink, MemArg, MemorySection, MemoryType,
    TypeSection, ValType,
};

/// Pages of the module's own memory (fixed: it never grows).
pub const MEMORY_PAGES: u64 = 4;
/// Most points per `eval` call: 24 bytes of input and 1 of output each fit in memory.
pub const MAX_BATCH: usize = 10_000;
/// Where `eval` reads the points (24 bytes each).
pub const POINTS_OFFSET: u32 = 0;
/// Where `eval` writes one verdict byte per point.
pub const VERDICTS_OFFSET: u32 = (MAX_BATCH * 24) as u32;
/// Where `bbox` writes its six f64.
pub const BBOX_OFFSET: u32 = VERDICTS_OFFSET + MAX_BATCH as u32;
/// Where the inline `exp` finds its table of 2^(j/128) (16 bytes an entry).
pub const EXP_TABLE_OFFSET: u32 = (MEMORY_PAGES as u32) * 65536 - 4096;

const VERDICT_RAISED: i32 = 2;
const VERDICT_NOT_BOOL: i32 = 3;
/// Not a verdict: an int left 64 bits, where Python would go on with a big int. The
/// host asks the interpreted tier about these points (see [`VERDICT_ASK_INTERPRETER`]).
const VERDICT_INT_OVERFLOW: i32 = VERDICT_ASK_INTERPRETER as i32;
/// The byte `eval` writes for a point only the interpreted tier can answer.
pub const VERDICT_ASK_INTERPRETER: u8 = 16;
/// Not a verdict, never written: straight code in front of a guarded rest pushes it
/// where the rest must run (see [`guarded_split`]).
const VERDICT_RUN_REST: i32 = 255;

fn val_type(t: Ty) -> ValType {
    match t {
        Ty::F64 => ValType::F64,
        Ty::I64 => ValType::I64,
        Ty::Bool => ValType::I32,
    }
}

/// The module's bytes. `m` must have passed `stpr_ir::validate`. With `pairs`, a
/// predicate that [`pairable`] accepts also gets the two-lane pass (see `Gen::eval`).
pub fn generate(m: &Module, pairs: bool) -> Vec<u8> {
    // Functions called out of the module; exp is inline.
    let used = m.funs_used();
    let inline_exp = used.contains(&Fun::Exp);
    let funs: Vec<Fun> = used.into_iter().filter(|f| *f != Fun::Exp).collect();
    let mut types = TypeSection::new();
    let mut imports = ImportSection::new();
    for (i, f) in funs.iter().enumerate() {
        let (params, result) = f.signature();
        types
            .ty()
            .function(params.iter().map(|t| val_type(*t)), [val_type(result)]);
        imports.import(
            "math",
            f.import_name(),
            wasm_encoder::EntityType::Function(i as u32),
        );
    }
    let base = funs.len() as u32;
    let (t_eval, t_bbox) = (base, base + 1);
    types.ty().function([ValType::I32; 3], [ValType::I32]);
    types.ty().function([ValType::I32], [ValType::I32]);
    let (f_eval, f_bbox) = (base, base + 1);

    // `eval` first: the fuel bound reads the first code entry (see super::compile).
    let mut functions = FunctionSection::new();
    functions.function(t_eval).function(t_bbox);
    let mut memory = MemorySection::new();
    memory.memory(MemoryType {
        minimum: MEMORY_PAGES,
        maximum: Some(MEMORY_PAGES),
        memory64: false,
        shared: false,
        page_size_log2: None,
    });
    let mut exports = ExportSection::new();
    exports.export("memory", ExportKind::Memory, 0);
    exports.export("eval", ExportKind::Func, f_eval);
    exports.export("bbox", ExportKind::Func, f_bbox);

    let mut code = CodeSection::new();
    code.function(&Gen::eval(
        &m.predicate,
        &funs,
        pairs && pairable(&m.predicate),
    ));
    match &m.bbox {
        Some(b) => code.function(&Gen::function(b, &funs, Kind::BBox)),
        None => {
            let mut f = Function::new([]);
            f.instructions().i32_const(0).end();
            code.function(&f)
        }
    };

    // The inline exp's table, only in modules that call exp: a data segment makes
    // wasmtime build a memory image for the module.
    let mut data = DataSection::new();
    if inline_exp {
        data.active(
            0,
            &ConstExpr::i32_const(EXP_TABLE_OFFSET as i32),
            E::TABLE
                .iter()
                .flat_map(|w| w.to_le_bytes())
                .collect::<Vec<u8>>(),
        );
    }

    let mut module = wasm_encoder::Module::new();
    module
        .section(&types)
        .section(&imports)
        .section(&functions)
        .section(&memory)
        .section(&exports)
        .section(&code)
        .section(&data);
    module.finish()
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Predicate,
    BBox,
}

#[derive(Clone, Copy, PartialEq)]
enum Label {
    If,
    Block,
}

/// How many points one pass of the generated code answers: one (scalar Wasm), or two
/// at once in `v128` lanes (f64x2; bools as all-ones/all-zeros 64-bit lanes, verdict
/// codes as i64 lanes), see [`Gen::eval`].
#[derive(Clone, Copy, PartialEq)]
enum Lanes {
    One,
    Two,
}

struct Gen<'a> {
    funs: &'a [Fun],
    kind: Kind,
    lanes: Lanes,
    /// Wasm local of IR slot 0 (the bbox function has its `out` pointer first).
    base: u32,
    labels: Vec<Label>,
    /// Scratch locals appended after the IR's, by type.
    scratch: Vec<ValType>,
    first_scratch: u32,
}

impl<'a> Gen<'a> {
    fn function(func: &Func, funs: &'a [Fun], kind: Kind) -> Function {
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
    fn eval(func: &Func, funs: &'a [Fun], pairs: bool) -> Function {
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

    fn scratch(&mut self, t: ValType) -> u32 {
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

    /// Pushes the verdict of `body` (which [`straight_suffixes`] accepted) without a
    /// branch: each early `if c: return r` pushes r's verdict and keeps `c`, the rest
    /// runs as if it had not returned, and one `select` per early return, innermost
    /// first, picks the first that applies (so the first in program order wins, as it
    /// would have). Assignments under a condition become `slot = select(new, old, c)`.
    /// Nothing here can trap (the IR's expressions cannot; see `straight_suffixes`),
    /// so running what the branches would have skipped changes no answer.
    fn straight_verdict(&mut self, s: &mut InstructionSink, body: &[Stmt]) {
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
    fn select_return(&mut self, s: &mut InstructionSink, c: &Expr, a: &[Stmt], b: &[Stmt]) {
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
    fn verdict(&mut self, s: &mut InstructionSink, r: &Ret) {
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
    fn code(&self, s: &mut InstructionSink, code: i32) {
        match self.lanes {
            Lanes::One => s.i32_const(code),
            Lanes::Two => s.v128_const(splat(code as i64 as u64)),
        };
    }

    /// `select` of the two values under the condition on the stack (a bool, or in
    /// two lanes a lane mask: then `bitselect`, which picks per lane).
    fn pick(&self, s: &mut InstructionSink) {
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

    fn expr(&mut self, s: &mut InstructionSink, e: &Expr) {
        // libm's pow returns x * x for y == 2 (after its 1 and NaN cases, which x * x
        // gives too): the same value without the call.
        if let Some(base) = e.squared() {
            let t = self.scratch(match self.lanes {
                Lanes::One => ValType::F64,
                Lanes::Two => ValType::V128,
            });
            self.expr(s, base);
            s.local_tee(t).local_get(t);
            return self.arith(s, BinOp::FMul);
        }
        if let Expr::Call(Fun::Exp, args) = e {
            if let [x] = args.as_slice() {
                self.expr(s, x);
                return match self.lanes {
                    Lanes::One => self.exp(s),
                    Lanes::Two => self.exp_two_lanes(s),
                };
            }
        }
        if self.lanes == Lanes::Two {
            return self.expr2(s, e);
        }
        match e {
            Expr::F(v) => {
                s.f64_const((*v).into());
            }
            Expr::I(v) => {
                s.i64_const(*v);
            }
            Expr::B(b) => {
                s.i32_const(*b as i32);
            }
            Expr::Local(l) => {
                s.local_get(self.base + *l as u32);
            }
            Expr::Un(op, a) => self.unop(s, *op, a),
            Expr::Bin(op, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                binop(s, *op);
            }
            Expr::Call(f, args) => {
                for a in args {
                    self.expr(s, a);
                }
                let idx = self.funs.iter().position(|g| g == f).unwrap_or(0);
                s.call(idx as u32);
            }
            Expr::Select(c, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                self.expr(s, c);
                s.select();
            }
        }
    }

    /// `stpr_ir::exp::exp` of the f64 on the stack, the same operations in the same
    /// order (so the same bits), straight-line but for its three early exits.
    fn exp(&mut self, s: &mut InstructionSink) {
        let f = |v: f64| wasm_encoder::Ieee64::from(v);
        let (x, kf, r, r2, y) = (
            self.scratch(ValType::F64),
            self.scratch(ValType::F64),
            self.scratch(ValType::F64),
            self.scratch(ValType::F64),
            self.scratch(ValType::F64),
        );
        let (k, e) = (self.scratch(ValType::I64), self.scratch(ValType::I64));
        let at = self.scratch(ValType::I32);
        let table = |offset: u64| MemArg {
            offset: EXP_TABLE_OFFSET as u64 + offset,
            align: 3,
            memory_index: 0,
        };
        s.local_set(x);
        s.block(BlockType::Result(ValType::F64));
        // NaN: itself; over OVER: inf; under UNDER: 0.
        s.local_get(x)
            .local_get(x)
            .local_get(x)
            .f64_ne()
            .br_if(0)
            .drop();
        s.f64_const(f(f64::INFINITY))
            .local_get(x)
            .f64_const(f(E::OVER))
            .f64_gt()
            .br_if(0)
            .drop();
        s.f64_const(f(0.0))
            .local_get(x)
            .f64_const(f(E::UNDER))
            .f64_lt()
            .br_if(0)
            .drop();
        // k = bits(t) - bits(SHIFT)
        self.exp_reduce(s, x, y, kf);
        s.local_get(y)
            .i64_reinterpret_f64()
            .i64_const(E::SHIFT.to_bits() as i64)
            .i64_sub()
            .local_tee(k);
        // at = (k & 127) * 16
        s.i64_const(127)
            .i64_and()
            .i32_wrap_i64()
            .i32_const(4)
            .i32_shl()
            .local_set(at);
        let high = |s: &mut InstructionSink| {
            s.local_get(at).f64_load(table(0));
        };
        let low = |s: &mut InstructionSink| {
            s.local_get(at).f64_load(table(8));
        };
        self.exp_polynomial(s, [x, kf, r, r2, y], &high, &low);
        // e = k >> 7, then y * 2^e in one or two exact steps and one rounding.
        s.local_get(k).i64_const(7).i64_shr_s().local_set(e);
        let pow2 = |s: &mut InstructionSink, bias: i64| {
            s.local_get(e)
                .i64_const(bias + 1023)
                .i64_add()
                .i64_const(52)
                .i64_shl()
                .f64_reinterpret_i64();
        };
        s.local_get(e).i64_const(1020).i64_gt_s();
        s.if_(BlockType::Result(ValType::F64));
        s.local_get(y);
        pow2(s, -2);
        s.f64_mul().f64_const(f(4.0)).f64_mul();
        s.else_();
        s.local_get(e).i64_const(-1020).i64_lt_s();
        s.if_(BlockType::Result(ValType::F64));
        s.local_get(y);
        pow2(s, 1000);
        s.f64_mul()
            .f64_const(f(f64::from_bits(((1023 - 1000) as u64) << 52)))
            .f64_mul();
        s.else_();
        s.local_get(y);
        pow2(s, 0);
        s.f64_mul();
        s.end().end();
        s.end();
    }

    /// [`Gen::expr`] in two lanes: the same operation on both, as `v128` instructions
    /// with the same per-lane result. Only for what [`pairable`] lets through.
    fn expr2(&mut self, s: &mut InstructionSink, e: &Expr) {
        match e {
            Expr::F(v) => {
                s.v128_const(splat(v.to_bits()));
            }
            Expr::I(v) => {
                s.v128_const(splat(*v as u64));
            }
            Expr::B(b) => {
                s.v128_const(if *b { -1 } else { 0 });
            }
            Expr::Local(l) => {
                s.local_get(self.base + *l as u32);
            }
            Expr::Un(op, a) => {
                self.expr(s, a);
                self.unop2(s, *op);
            }
            Expr::Bin(op, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                self.binop2(s, *op);
            }
            // Refused by `pairable` (but exp and squaring, which `expr` emits):
            // calls out of the module (and the int/float conversions) would go lane
            // by lane, at more fuel a point than the one-point pass. Never emitted; a
            // trap, not an answer, if it were.
            Expr::Call(..) => {
                debug_assert!(false, "a call in the two-lane pass");
                s.unreachable();
            }
            Expr::Select(c, a, b) => {
                self.expr(s, a);
                self.expr(s, b);
                self.expr(s, c);
                s.v128_bitselect();
            }
        }
    }

    fn unop2(&mut self, s: &mut InstructionSink, op: UnOp) {
        match op {
            UnOp::FNeg => s.f64x2_neg(),
            UnOp::FAbs => s.f64x2_abs(),
            UnOp::FSqrt => s.f64x2_sqrt(),
            UnOp::FFloor => s.f64x2_floor(),
            UnOp::FCeil => s.f64x2_ceil(),
            UnOp::FTrunc => s.f64x2_trunc(),
            UnOp::FNearest => s.f64x2_nearest(),
            UnOp::FIsNan => {
                let t = self.scratch(ValType::V128);
                s.local_tee(t).local_get(t).f64x2_ne()
            }
            UnOp::FIsInf => s
                .f64x2_abs()
                .v128_const(splat(f64::INFINITY.to_bits()))
                .f64x2_eq(),
            UnOp::FIsFinite => s
                .f64x2_abs()
                .v128_const(splat(f64::INFINITY.to_bits()))
                .f64x2_lt(),
            // Both wrap, as the scalar forms (0 - a; i64::MIN stays itself).
            UnOp::INeg => s.i64x2_neg(),
            UnOp::IAbs => s.i64x2_abs(),
            // A true lane is -1: negated, 1.
            UnOp::BToI => s.i64x2_neg(),
            UnOp::Not => s.v128_not(),
            // No i64 <-> f64 conversion in Wasm's v128: refused by `pairable`.
            UnOp::IToF | UnOp::FToI => {
                debug_assert!(false, "an int/float conversion in the two-lane pass");
                s.unreachable()
            }
        };
    }

    fn binop2(&mut self, s: &mut InstructionSink, op: BinOp) {
        use BinOp::*;
        match op {
            FAdd => s.f64x2_add(),
            FSub => s.f64x2_sub(),
            FMul => s.f64x2_mul(),
            FDiv => s.f64x2_div(),
            // copysign(a, b): b's sign bit, a's other bits.
            FCopysign => {
                let (a, b) = (self.scratch(ValType::V128), self.scratch(ValType::V128));
                s.local_set(b).local_set(a).local_get(b).local_get(a);
                s.v128_const(splat(1 << 63)).v128_bitselect()
            }
            FEq => s.f64x2_eq(),
            FNe => s.f64x2_ne(),
            FLt => s.f64x2_lt(),
            FLe => s.f64x2_le(),
            FGt => s.f64x2_gt(),
            FGe => s.f64x2_ge(),
            IAdd => s.i64x2_add(),
            ISub => s.i64x2_sub(),
            IMul => s.i64x2_mul(),
            IEq => s.i64x2_eq(),
            INe => s.i64x2_ne(),
            ILt => s.i64x2_lt_s(),
            ILe => s.i64x2_le_s(),
            IGt => s.i64x2_gt_s(),
            IGe => s.i64x2_ge_s(),
            BAnd => s.v128_and(),
            BOr => s.v128_or(),
            BEq => s.i64x2_eq(),
        };
    }

    /// An f64 constant, or two copies in two lanes.
    fn float(&self, s: &mut InstructionSink, v: f64) {
        match self.lanes {
            Lanes::One => s.f64_const(v.into()),
            Lanes::Two => s.v128_const(splat(v.to_bits())),
        };
    }

    /// `+`, `-` or `*` (`op`) of f64s, or of f64x2 lanes.
    fn arith(&self, s: &mut InstructionSink, op: BinOp) {
        match (self.lanes, op) {
            (Lanes::One, _) => binop(s, op),
            (Lanes::Two, BinOp::FAdd) => {
                s.f64x2_add();
            }
            (Lanes::Two, BinOp::FSub) => {
                s.f64x2_sub();
            }
            (Lanes::Two, BinOp::FMul) => {
                s.f64x2_mul();
            }
            (Lanes::Two, _) => {
                debug_assert!(false, "arith is + - * only");
                s.unreachable();
            }
        }
    }

    /// `exp`'s first step in either pass: `t = x * INV + SHIFT` into `y`, and
    /// `kf = t - SHIFT` (k rounded, as a float).
    fn exp_reduce(&self, s: &mut InstructionSink, x: u32, y: u32, kf: u32) {
        use BinOp::{FAdd, FMul, FSub};
        s.local_get(x);
        self.float(s, E::INV_LN2_128);
        self.arith(s, FMul);
        self.float(s, E::SHIFT);
        self.arith(s, FAdd);
        s.local_tee(y);
        self.float(s, E::SHIFT);
        self.arith(s, FSub);
        s.local_set(kf);
    }

    /// `exp`'s core in either pass, into `y`: `r = (x - kf * HI) - kf * LO`, then
    /// `th + (tl + th * p)` with `p = r + (r2 * (C2 + r * C3) + (r2 * r2) * (C4 + r *
    /// C5))`; `high` and `low` push the table entry's two parts.
    fn exp_polynomial(
        &self,
        s: &mut InstructionSink,
        [x, kf, r, r2, y]: [u32; 5],
        high: &dyn Fn(&mut InstructionSink),
        low: &dyn Fn(&mut InstructionSink),
    ) {
        use BinOp::{FAdd, FMul, FSub};
        s.local_get(x).local_get(kf);
        self.float(s, E::LN2_128_HI);
        self.arith(s, FMul);
        self.arith(s, FSub);
        s.local_get(kf);
        self.float(s, E::LN2_128_LO);
        self.arith(s, FMul);
        self.arith(s, FSub);
        s.local_set(r);
        high(s);
        low(s);
        high(s);
        s.local_get(r);
        s.local_get(r).local_get(r);
        self.arith(s, FMul);
        s.local_tee(r2);
        // C2 + r * C3, times r2
        self.float(s, E::C2);
        s.local_get(r);
        self.float(s, E::C3);
        self.arith(s, FMul);
        self.arith(s, FAdd);
        self.arith(s, FMul);
        // (r2 * r2) * (C4 + r * C5)
        s.local_get(r2).local_get(r2);
        self.arith(s, FMul);
        self.float(s, E::C4);
        s.local_get(r);
        self.float(s, E::C5);
        self.arith(s, FMul);
        self.arith(s, FAdd);
        self.arith(s, FMul);
        // p, then th * p, tl + it, th + that
        self.arith(s, FAdd);
        self.arith(s, FAdd);
        self.arith(s, FMul);
        self.arith(s, FAdd);
        self.arith(s, FAdd);
        s.local_set(y);
    }

    /// [`Gen::exp`] in two lanes: the same operations lane by lane (so the same bits),
    /// with its branches made selects: both lanes run the main path (nothing there
    /// can trap: the table index is masked to 0..127), the scaling's split of 2^e and
    /// the special cases (NaN, overflow, underflow) are picked per lane.
    fn exp_two_lanes(&mut self, s: &mut InstructionSink) {
        let c = |v: f64| splat(v.to_bits());
        let [x, kf, r, r2, y, k, e, lanes] = [(); 8].map(|_| self.scratch(ValType::V128));
        let at = self.scratch(ValType::I32);
        let table = MemArg {
            offset: EXP_TABLE_OFFSET as u64,
            align: 4,
            memory_index: 0,
        };
        s.local_set(x);
        // k = bits(t) - bits(SHIFT)
        self.exp_reduce(s, x, y, kf);
        s.local_get(y)
            .v128_const(splat(E::SHIFT.to_bits()))
            .i64x2_sub()
            .local_set(k);
        // (th, tl) of each lane's entry (k & 127), one 16-byte load per lane, then
        // the two highs in one vector (`lanes`) and the two lows in the other (`y`).
        for lane in 0..2u8 {
            s.local_get(k)
                .i64x2_extract_lane(lane)
                .i32_wrap_i64()
                .i32_const(127)
                .i32_and()
                .i32_const(4)
                .i32_shl()
                .local_set(at);
            s.local_get(at).v128_load(table);
            s.local_set(if lane == 0 { lanes } else { y });
        }
        s.local_get(lanes)
            .local_get(y)
            .i8x16_shuffle(lane_bytes(8, 24));
        s.local_get(lanes)
            .local_get(y)
            .i8x16_shuffle(lane_bytes(0, 16))
            .local_set(lanes);
        // The lows into `y`; `lanes` holds the highs.
        s.local_set(y);
        // `y` holds the lows until the polynomial's value replaces them.
        let high = |s: &mut InstructionSink| {
            s.local_get(lanes);
        };
        let low = |s: &mut InstructionSink| {
            s.local_get(y);
        };
        self.exp_polynomial(s, [x, kf, r, r2, y], &high, &low);
        // e = k >> 7, then y * 2^e as the scalar form scales: (y * 2^(e - d)) * 2^d
        // with d = 2 above e = 1020, -1000 below -1020, else 0 (times 1.0: exact).
        s.local_get(k).i32_const(7).i64x2_shr_s().local_set(e);
        s.v128_const(splat(2))
            .v128_const(splat(-1000i64 as u64))
            .v128_const(0)
            .local_get(e)
            .v128_const(splat(-1020i64 as u64))
            .i64x2_lt_s()
            .v128_bitselect()
            .local_get(e)
            .v128_const(splat(1020))
            .i64x2_gt_s()
            .v128_bitselect()
            .local_set(kf); // d (kf is not needed any more)
        let pow2 = |s: &mut InstructionSink| {
            s.v128_const(splat(1023))
                .i64x2_add()
                .i32_const(52)
                .i64x2_shl();
        };
        s.local_get(y).local_get(e).local_get(kf).i64x2_sub();
        pow2(s);
        s.f64x2_mul().local_get(kf);
        pow2(s);
        s.f64x2_mul();
        // NaN: itself; over OVER: inf; under UNDER: 0 (the scalar form's early exits).
        s.local_set(y);
        s.v128_const(0)
            .local_get(y)
            .local_get(x)
            .v128_const(c(E::UNDER))
            .f64x2_lt()
            .v128_bitselect();
        s.local_set(y);
        s.v128_const(c(f64::INFINITY))
            .local_get(y)
            .local_get(x)
            .v128_const(c(E::OVER))
            .f64x2_gt()
            .v128_bitselect();
        s.local_set(y);
        s.local_get(x)
            .local_get(y)
            .local_get(x)
            .local_get(x)
            .f64x2_ne()
            .v128_bitselect();
    }

    fn unop(&mut self, s: &mut InstructionSink, op: UnOp, a: &Expr) {
        if op == UnOp::INeg {
            s.i64_const(0);
            self.expr(s, a);
            s.i64_sub();
            return;
        }
        self.expr(s, a);
        match op {
            UnOp::FNeg => s.f64_neg(),
            UnOp::FAbs => s.f64_abs(),
            UnOp::FSqrt => s.f64_sqrt(),
            UnOp::FFloor => s.f64_floor(),
            UnOp::FCeil => s.f64_ceil(),
            UnOp::FTrunc => s.f64_trunc(),
            UnOp::FNearest => s.f64_nearest(),
            UnOp::FIsNan => {
                let t = self.scratch(ValType::F64);
                s.local_tee(t).local_get(t).f64_ne()
            }
            UnOp::FIsInf => s.f64_abs().f64_const(f64::INFINITY.into()).f64_eq(),
            UnOp::FIsFinite => s.f64_abs().f64_const(f64::INFINITY.into()).f64_lt(),
            UnOp::IToF => s.f64_convert_i64_s(),
            // Saturating: never traps; the lowering checked the range before.
            UnOp::FToI => s.i64_trunc_sat_f64_s(),
            UnOp::IAbs => {
                let t = self.scratch(ValType::I64);
                s.local_set(t)
                    .i64_const(0)
                    .local_get(t)
                    .i64_sub()
                    .local_get(t);
                s.local_get(t).i64_const(0).i64_lt_s().select()
            }
            UnOp::BToI => s.i64_extend_i32_u(),
            UnOp::Not => s.i32_eqz(),
            UnOp::INeg => s,
        };
    }
}

/// The `i8x16.shuffle` lanes of a `v128` made of the 8 bytes at `a` and the 8 bytes
/// at `b` of its two operands' 32 (the second operand's bytes are 16..32).
fn lane_bytes(a: u8, b: u8) -> [u8; 16] {
    std::array::from_fn(|i| if i < 8 { a + i as u8 } else { b + i as u8 - 8 })
}

/// Two copies of `bits`, one per 64-bit lane.
fn splat(bits: u64) -> i128 {
    ((bits as u128) << 64 | bits as u128) as i128
}

/// Whether the predicate can have a two-lane pass (see [`Gen::eval`]): it runs as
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
fn branchless(a: &[Stmt], b: &[Stmt]) -> bool {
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
fn early_return<'s>(a: &'s [Stmt], b: &[Stmt]) -> Option<&'s Ret> {
    match (a, b) {
        ([Stmt::Return(r)], []) => Some(r),
        _ => None,
    }
}

/// Expression nodes of `e`, calls weighted.
fn cost(e: &Expr) -> usize {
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

fn has_call(e: &Expr) -> bool {
    let mut seen = false;
    stpr_ir::visit_expr(e, &mut |x| seen |= matches!(x, Expr::Call(..)));
    seen
}

fn ret_cost(r: &Ret) -> usize {
    match r {
        Ret::Value(es) => es.iter().map(cost).sum(),
        _ => 0,
    }
}

/// Cost of assignment-only sides `a` and `b` run both, or None when a side holds
/// anything else or a call, or the two cost over [`BRANCHLESS_NODES`].
fn sets_cost(a: &[Stmt], b: &[Stmt]) -> Option<usize> {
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
fn straight_suffixes(body: &[Stmt]) -> Vec<Option<(usize, usize)>> {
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
fn guarded_split(body: &[Stmt]) -> Option<(Vec<Stmt>, &[Stmt])> {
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
fn two_return_cost(a: &[Stmt], b: &[Stmt]) -> Option<usize> {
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

fn binop(s: &mut InstructionSink, op: BinOp) {
    use BinOp::*;
    match op {
        FAdd => s.f64_add(),
        FSub => s.f64_sub(),
        FMul => s.f64_mul(),
        FDiv => s.f64_div(),
        FCopysign => s.f64_copysign(),
        FEq => s.f64_eq(),
        FNe => s.f64_ne(),
        FLt => s.f64_lt(),
        FLe => s.f64_le(),
        FGt => s.f64_gt(),
        FGe => s.f64_ge(),
        IAdd => s.i64_add(),
        ISub => s.i64_sub(),
        IMul => s.i64_mul(),
        IEq => s.i64_eq(),
        INe => s.i64_ne(),
        ILt => s.i64_lt_s(),
        ILe => s.i64_le_s(),
        IGt => s.i64_gt_s(),
        IGe => s.i64_ge_s(),
        BAnd => s.i32_and(),
        BOr => s.i32_or(),
        BEq => s.i32_eq(),
    };
}

trait DropNothing {
    fn drop_nothing(&mut self);
}
impl DropNothing for InstructionSink<'_> {
    fn drop_nothing(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Operators of `eval` (the first code entry, the predicate inlined) that `pick`s.
    fn ops_in_eval(wasm: &[u8], pick: fn(&wasmparser::Operator) -> bool) -> usize {
        use wasmparser::{Parser, Payload};
        for p in Parser::new(0).parse_all(wasm) {
            if let Payload::CodeSectionEntry(body) = p.unwrap() {
                let mut ops = body.get_operators_reader().unwrap();
                let mut n = 0;
                while !ops.eof() {
                    n += pick(&ops.read().unwrap()) as usize;
                }
                return n;
            }
        }
        0
    }

    fn calls_in_predicate(wasm: &[u8]) -> usize {
        ops_in_eval(wasm, |o| matches!(o, wasmparser::Operator::Call { .. }))
    }

    /// Branches in the loop of `eval` (`if`, `br_if`) other than the loop's exit and
    /// the choice of the two-lane pass.
    fn branches_in_loop(wasm: &[u8]) -> usize {
        use wasmparser::Operator;
        let two_lanes = ops_in_eval(wasm, |o| matches!(o, Operator::V128Load { .. })) > 0;
        ops_in_eval(wasm, |o| {
            matches!(o, Operator::If { .. } | Operator::BrIf { .. })
        }) - 1
            - two_lanes as usize
    }

    /// The camera-cone shape: `ok = a or b` (an assignment-only `if`), an early
    /// `return False`, an error check, and a two-way return.
    #[test]
    fn early_returns_and_short_circuits_compile_without_branches() {
        let (x, y) = (|| Expr::Local(0), || Expr::Local(1));
        let lt = |a: Expr, v: f64| Expr::Bin(BinOp::FLt, Box::new(a), Box::new(Expr::F(v)));
        let body = vec![
            Stmt::Set(3, lt(x(), 0.3)),
            Stmt::If(
                Expr::Un(UnOp::Not, Box::new(Expr::Local(3))),
                vec![Stmt::Set(3, lt(Expr::Un(UnOp::FNeg, Box::new(x())), -9.0))],
                vec![],
            ),
            Stmt::If(
                Expr::Local(3),
                vec![Stmt::Return(Ret::Value(vec![Expr::B(false)]))],
                vec![],
            ),
            Stmt::If(
                lt(y(), -100.0),
                vec![Stmt::Return(Ret::Raise(stpr_ir::ErrKind::MathDomain))],
                vec![],
            ),
            Stmt::If(
                lt(y(), 1.0),
                vec![Stmt::Return(Ret::Value(vec![lt(x(), 2.0)]))],
                vec![Stmt::Return(Ret::Value(vec![Expr::Local(3)]))],
            ),
        ];
        let m = |body: Vec<Stmt>| Module {
            object: "o".into(),
            predicate: Func {
                params: 3,
                locals: vec![Ty::F64, Ty::F64, Ty::F64, Ty::Bool],
                body,
            },
            bbox: None,
        };
        assert_eq!(branches_in_loop(&generate(&m(body.clone()), true)), 0);
        // A loop label keeps its branches (the exit is a branch by nature).
        let mut looped = vec![Stmt::Block(vec![Stmt::If(
            lt(x(), 0.0),
            vec![Stmt::Exit(0)],
            vec![],
        )])];
        looped.extend(body);
        assert!(branches_in_loop(&generate(&m(looped), true)) > 0);
    }

    #[test]
    fn squaring_is_a_multiply_and_other_powers_call_pow() {
        let pred = |y: f64| Module {
            object: "o".into(),
            predicate: Func {
                params: 3,
                locals: vec![Ty::F64; 3],
                body: vec![Stmt::Return(Ret::Value(vec![Expr::Bin(
                    BinOp::FGt,
                    Box::new(Expr::Call(Fun::Pow, vec![Expr::Local(0), Expr::F(y)])),
                    Box::new(Expr::F(1.0)),
                )]))],
            },
            bbox: None,
        };
        assert_eq!(calls_in_predicate(&generate(&pred(2.0), true)), 0);
        // A call out of the module: no two-lane pass, one call.
        assert_eq!(calls_in_predicate(&generate(&pred(3.0), true)), 1);
        // The equality the shortcut rests on, at the awkward values.
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e200,
            -1e-200,
            5e-324,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1.1,
            -3.7,
        ] {
            assert_eq!(
                stpr_ir::mathlib::pow(x, 2.0).to_bits(),
                (x * x).to_bits(),
                "{x}"
            );
        }
        assert!(stpr_ir::mathlib::pow(f64::NAN, 2.0).is_nan());
    }
}
