//! Reference evaluator: the point semantics of the IR, written for clarity. The
//! compiled Wasm must agree with it bit for bit; the lowering uses it to fold module
//! constants. Only for modules that passed [`crate::validate`] (it does not re-check
//! types; on an ill-typed module it returns wrong answers but never panics).

use crate::{mathlib, BinOp, ErrKind, Expr, Fun, Func, Module, Ret, Stmt, UnOp};

/// Verdict codes are the guest's `Verdict` bytes: 0 allowed, 1 forbidden, 2 raised,
/// 3 not a bool.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvalVerdict {
    Allowed,
    Forbidden,
    Raised(ErrKind),
    NotBool,
}

impl EvalVerdict {
    pub fn code(self) -> u8 {
        match self {
            EvalVerdict::Allowed => 0,
            EvalVerdict::Forbidden => 1,
            EvalVerdict::Raised(_) => 2,
            EvalVerdict::NotBool => 3,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Val {
    F(f64),
    I(i64),
    B(bool),
}

impl Val {
    fn f(self) -> f64 {
        match self {
            Val::F(v) => v,
            _ => f64::NAN,
        }
    }
    fn i(self) -> i64 {
        match self {
            Val::I(v) => v,
            _ => 0,
        }
    }
    fn b(self) -> bool {
        matches!(self, Val::B(true))
    }
}

enum Flow {
    Next,
    Exit(u32),
    Return(Ret2),
}

enum Ret2 {
    Values(Vec<Val>),
    NotBool,
    Raise(ErrKind),
}

pub fn eval_predicate(m: &Module, x: f64, y: f64, z: f64) -> EvalVerdict {
    match run(&m.predicate, &[x, y, z]) {
        Ret2::Values(v) if v.len() == 1 => {
            if v[0].b() {
                EvalVerdict::Forbidden
            } else {
                EvalVerdict::Allowed
            }
        }
        Ret2::Values(_) | Ret2::NotBool => EvalVerdict::NotBool,
        Ret2::Raise(k) => EvalVerdict::Raised(k),
    }
}

/// `Ok(None)` when the module has no bounding box; the six values are not yet checked
/// for finiteness or order (the host does that for both tiers).
pub fn eval_bbox(m: &Module) -> Result<Option<[f64; 6]>, ErrKind> {
    let Some(b) = &m.bbox else { return Ok(None) };
    match run(b, &[]) {
        Ret2::Values(v) if v.len() == 6 => {
            let mut out = [0.0; 6];
            for (o, v) in out.iter_mut().zip(v) {
                *o = v.f();
            }
            Ok(Some(out))
        }
        Ret2::Raise(k) => Err(k),
        _ => Err(ErrKind::BadBox),
    }
}

fn run(f: &Func, params: &[f64]) -> Ret2 {
    let mut locals = run_locals(f);
    for (l, p) in locals.iter_mut().zip(params) {
        *l = Val::F(*p);
    }
    match stmts(&f.body, &mut locals) {
        Flow::Return(r) => r,
        _ if f.params == 0 => Ret2::Raise(ErrKind::BadBox),
        _ => Ret2::NotBool,
    }
}

/// Runs `body` over fresh locals of the given types (no parameters) and then evaluates
/// `results`: how the lowering folds module-level constants. `Err` if the body raised.
pub fn eval_values(
    locals: &[crate::Ty],
    body: &[Stmt],
    results: &[Expr],
) -> Result<Vec<Val>, ErrKind> {
    let f = Func {
        params: 0,
        locals: locals.to_vec(),
        body: Vec::new(),
    };
    let mut vals = run_locals(&f);
    match stmts(body, &mut vals) {
        Flow::Return(Ret2::Raise(k)) => Err(k),
        Flow::Return(_) | Flow::Exit(_) => Err(ErrKind::Type),
        Flow::Next => Ok(results.iter().map(|e| expr(e, &vals)).collect()),
    }
}

fn run_locals(f: &Func) -> Vec<Val> {
    f.locals
        .iter()
        .map(|t| match t {
            crate::Ty::F64 => Val::F(0.0),
            crate::Ty::I64 => Val::I(0),
            crate::Ty::Bool => Val::B(false),
        })
        .collect()
}

fn stmts(body: &[Stmt], locals: &mut Vec<Val>) -> Flow {
    for s in body {
        let flow = match s {
            Stmt::Set(slot, e) => {
                let v = expr(e, locals);
                if let Some(l) = locals.get_mut(*slot as usize) {
                    *l = v;
                }
                Flow::Next
            }
            Stmt::If(c, a, b) => {
                if expr(c, locals).b() {
                    stmts(a, locals)
                } else {
                    stmts(b, locals)
                }
            }
            Stmt::Block(b) => match stmts(b, locals) {
                Flow::Exit(0) => Flow::Next,
                Flow::Exit(n) => Flow::Exit(n - 1),
                other => other,
            },
            Stmt::Exit(n) => Flow::Exit(*n),
            Stmt::Return(Ret::Value(es)) => {
                Flow::Return(Ret2::Values(es.iter().map(|e| expr(e, locals)).collect()))
            }
            Stmt::Return(Ret::NotBool) => Flow::Return(Ret2::NotBool),
            Stmt::Return(Ret::Raise(k)) => Flow::Return(Ret2::Raise(*k)),
        };
        if !matches!(flow, Flow::Next) {
            return flow;
        }
    }
    Flow::Next
}

pub fn expr(e: &Expr, locals: &[Val]) -> Val {
    match e {
        Expr::F(v) => Val::F(*v),
        Expr::I(v) => Val::I(*v),
        Expr::B(v) => Val::B(*v),
        Expr::Local(s) => locals.get(*s as usize).copied().unwrap_or(Val::F(f64::NAN)),
        Expr::Un(op, a) => unop(*op, expr(a, locals)),
        Expr::Bin(op, a, b) => binop(*op, expr(a, locals), expr(b, locals)),
        Expr::Call(f, args) => {
            let vals: Vec<Val> = args.iter().map(|a| expr(a, locals)).collect();
            call(*f, &vals)
        }
        Expr::Select(c, a, b) => {
            let (c, a, b) = (expr(c, locals), expr(a, locals), expr(b, locals));
            if c.b() {
                a
            } else {
                b
            }
        }
    }
}

pub fn unop(op: UnOp, a: Val) -> Val {
    use UnOp::*;
    match op {
        FNeg => Val::F(-a.f()),
        FAbs => Val::F(a.f().abs()),
        FSqrt => Val::F(a.f().sqrt()),
        FFloor => Val::F(a.f().floor()),
        FCeil => Val::F(a.f().ceil()),
        FTrunc => Val::F(a.f().trunc()),
        FNearest => Val::F(a.f().round_ties_even()),
        FIsNan => Val::B(a.f().is_nan()),
        FIsInf => Val::B(a.f().is_infinite()),
        FIsFinite => Val::B(a.f().is_finite()),
        IToF => Val::F(a.i() as f64),
        FToI => Val::I(a.f() as i64),
        INeg => Val::I(a.i().wrapping_neg()),
        IAbs => Val::I(a.i().wrapping_abs()),
        BToI => Val::I(a.b() as i64),
        Not => Val::B(!a.b()),
    }
}

pub fn binop(op: BinOp, a: Val, b: Val) -> Val {
    use BinOp::*;
    match op {
        FAdd => Val::F(a.f() + b.f()),
        FSub => Val::F(a.f() - b.f()),
        FMul => Val::F(a.f() * b.f()),
        FDiv => Val::F(a.f() / b.f()),
        FCopysign => Val::F(a.f().copysign(b.f())),
        FEq => Val::B(a.f() == b.f()),
        FNe => Val::B(a.f() != b.f()),
        FLt => Val::B(a.f() < b.f()),
        FLe => Val::B(a.f() <= b.f()),
        FGt => Val::B(a.f() > b.f()),
        FGe => Val::B(a.f() >= b.f()),
        IAdd => Val::I(a.i().wrapping_add(b.i())),
        ISub => Val::I(a.i().wrapping_sub(b.i())),
        IMul => Val::I(a.i().wrapping_mul(b.i())),
        IEq => Val::B(a.i() == b.i()),
        INe => Val::B(a.i() != b.i()),
        ILt => Val::B(a.i() < b.i()),
        ILe => Val::B(a.i() <= b.i()),
        IGt => Val::B(a.i() > b.i()),
        IGe => Val::B(a.i() >= b.i()),
        BAnd => Val::B(a.b() & b.b()),
        BOr => Val::B(a.b() | b.b()),
        BEq => Val::B(a.b() == b.b()),
    }
}

pub fn call(f: Fun, args: &[Val]) -> Val {
    let i = |k: usize| args.get(k).map_or(0, |v| v.i());
    match f {
        Fun::IFloorDiv => Val::I(if i(1) == 0 {
            0
        } else {
            mathlib::i_floordiv(i(0), i(1))
        }),
        Fun::IMod => Val::I(if i(1) == 0 {
            0
        } else {
            mathlib::i_mod(i(0), i(1))
        }),
        Fun::IAddOv => Val::B(i(0).checked_add(i(1)).is_none()),
        Fun::ISubOv => Val::B(i(0).checked_sub(i(1)).is_none()),
        Fun::IMulOv => Val::B(i(0).checked_mul(i(1)).is_none()),
        Fun::IDivOv => Val::B(i(0) == i64::MIN && i(1) == -1),
        Fun::ICmpF => Val::I(mathlib::i_cmp_f(
            i(0),
            args.get(1).map_or(f64::NAN, |v| v.f()),
        )),
        _ => {
            let fs: Vec<f64> = args.iter().map(|v| v.f()).collect();
            let want = f.signature().0.len();
            if fs.len() != want {
                return Val::F(f64::NAN);
            }
            Val::F(mathlib::call_f(f, &fs))
        }
    }
}
