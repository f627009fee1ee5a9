//! stpr-ir: the typed intermediate form of a compiled constraint predicate.
//!
//! A [`Module`] holds two functions: the predicate `(x, y, z) -> verdict` and, if the
//! source had one, the bounding box `() -> 6 floats`. Helpers are inlined and `for`
//! loops unrolled by the lowering, so the IR has no calls and no loops: only typed
//! local slots, pure total expressions, `if`, labelled blocks with exits, and returns.
//!
//! Every Python exception is an explicit [`Stmt::Return`] of [`Ret::Raise`] under an
//! explicit condition, never a side effect of an op. That keeps each op a pure function
//! of its operands, which is what lets a second interpretation (intervals with outward
//! rounding, comparisons true/false/unknown) reuse the same op set unchanged: it only
//! has to say for each op how it maps intervals, and treat an `if` on "unknown" as both.

pub mod codec;
pub mod eval;
pub mod exp;
pub mod guard;
pub mod interval;
pub mod mathlib;
pub mod prune;
pub mod validate;

pub use codec::{decode, encode, DecodeError};
pub use eval::{eval_bbox, eval_predicate, eval_values, EvalVerdict, Val};
pub use validate::{validate, Limits, ValidateError};

/// The three value types. `I64` is Python's int restricted to 64 bits: an operation
/// whose exact result does not fit is checked by the lowering and ends the point as
/// [`ErrKind::IntOverflow`] (an Error verdict, where Python would have gone on).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Ty {
    F64,
    I64,
    Bool,
}

/// Local slot index. Slots `0..params` are the parameters.
pub type Slot = u16;

#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    F(f64),
    I(i64),
    B(bool),
    Local(Slot),
    Un(UnOp, Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    /// Pure library function over floats (and a few rare int helpers).
    Call(Fun, Vec<Expr>),
    /// `if c { a } else { b }` with both sides evaluated: they are pure and total.
    Select(Box<Expr>, Box<Expr>, Box<Expr>),
}

impl Expr {
    /// The same program: structural equality with float constants compared by their
    /// bits (the derived `==` compares them by value, so `0.0 == -0.0` and NaN differs
    /// from itself; but `atan2(0.0, -1)` is pi and `atan2(-0.0, -1)` is -pi).
    pub fn same(&self, other: &Expr) -> bool {
        if core::ptr::eq(self, other) {
            return true;
        }
        match (self, other) {
            (Expr::F(x), Expr::F(y)) => x.to_bits() == y.to_bits(),
            (Expr::I(x), Expr::I(y)) => x == y,
            (Expr::B(x), Expr::B(y)) => x == y,
            (Expr::Local(x), Expr::Local(y)) => x == y,
            (Expr::Un(o, x), Expr::Un(p, y)) => o == p && x.same(y),
            (Expr::Bin(o, x0, x1), Expr::Bin(p, y0, y1)) => o == p && x0.same(y0) && x1.same(y1),
            (Expr::Call(f, xs), Expr::Call(g, ys)) => {
                f == g && xs.len() == ys.len() && xs.iter().zip(ys).all(|(x, y)| x.same(y))
            }
            (Expr::Select(c, x0, x1), Expr::Select(d, y0, y1)) => {
                c.same(d) && x0.same(y0) && x1.same(y1)
            }
            _ => false,
        }
    }

    /// The base of `pow(base, 2.0)`, whose value is `base * base` (libm's pow returns
    /// `x * x` for `y == 2`), so code generation and analyses may treat it as a square.
    pub fn squared(&self) -> Option<&Expr> {
        match self {
            Expr::Call(Fun::Pow, args) => match args.as_slice() {
                [base, Expr::F(y)] if y.to_bits() == 2f64.to_bits() => Some(base),
                _ => None,
            },
            _ => None,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnOp {
    FNeg,
    FAbs,
    FSqrt,
    FFloor,
    FCeil,
    FTrunc,
    /// Round half to even (Python's `round(x)` before the int conversion).
    FNearest,
    FIsNan,
    FIsInf,
    FIsFinite,
    /// Exact for |v| <= 2^53, correctly rounded beyond (as Python's `float(int)`).
    IToF,
    /// Truncation toward zero, saturating; the lowering checks the range first.
    FToI,
    INeg,
    IAbs,
    BToI,
    Not,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    FAdd,
    FSub,
    FMul,
    FDiv,
    FCopysign,
    FEq,
    FNe,
    FLt,
    FLe,
    FGt,
    FGe,
    /// Wrapping; the lowering pairs each with an overflow check.
    IAdd,
    ISub,
    IMul,
    IEq,
    INe,
    ILt,
    ILe,
    IGt,
    IGe,
    BAnd,
    BOr,
    BEq,
}

/// Library functions. Float ones are the C99 functions of the `libm` crate (see
/// [`mathlib`]), plus CPython's own algorithms where Python does not call libm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Fun {
    Exp,
    Log,
    Log2,
    Log10,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Atan2,
    Pow,
    Fmod,
    /// C `hypot`, numpy's hypot (not Python's `math.hypot`, which is [`Fun::Norm2`]).
    Hypot,
    /// CPython's `vector_norm` over 2, 3 or 4 coordinates (`math.hypot`, `math.dist`).
    Norm2,
    Norm3,
    Norm4,
    /// Python float `%` and `//` for a nonzero divisor.
    PyMod,
    PyFloorDiv,
    /// Python int `//` and `%` (floor semantics) for a nonzero divisor, no overflow.
    IFloorDiv,
    IMod,
    /// Whether `a + b`, `a - b`, `a * b`, `a // b` overflow i64 (bool).
    IAddOv,
    ISubOv,
    IMulOv,
    IDivOv,
    /// Exact comparison of an int with a float: -1, 0, 1, or 2 when the float is NaN.
    ICmpF,
}

impl Fun {
    /// Argument types and result type.
    pub fn signature(self) -> (&'static [Ty], Ty) {
        use Fun::*;
        use Ty::*;
        match self {
            Exp | Log | Log2 | Log10 | Sin | Cos | Tan | Asin | Acos | Atan => (&[F64], F64),
            Atan2 | Pow | Fmod | Hypot | Norm2 | PyMod | PyFloorDiv => (&[F64, F64], F64),
            Norm3 => (&[F64, F64, F64], F64),
            Norm4 => (&[F64, F64, F64, F64], F64),
            IFloorDiv | IMod => (&[I64, I64], I64),
            IAddOv | ISubOv | IMulOv | IDivOv => (&[I64, I64], Bool),
            ICmpF => (&[I64, F64], I64),
        }
    }
    /// The name under which the compiled module imports it from module `"math"`.
    pub fn import_name(self) -> &'static str {
        use Fun::*;
        match self {
            Exp => "exp",
            Log => "log",
            Log2 => "log2",
            Log10 => "log10",
            Sin => "sin",
            Cos => "cos",
            Tan => "tan",
            Asin => "asin",
            Acos => "acos",
            Atan => "atan",
            Atan2 => "atan2",
            Pow => "pow",
            Fmod => "fmod",
            Hypot => "hypot",
            Norm2 => "norm2",
            Norm3 => "norm3",
            Norm4 => "norm4",
            PyMod => "py_mod",
            PyFloorDiv => "py_floordiv",
            IFloorDiv => "i_floordiv",
            IMod => "i_mod",
            IAddOv => "i_add_ov",
            ISubOv => "i_sub_ov",
            IMulOv => "i_mul_ov",
            IDivOv => "i_div_ov",
            ICmpF => "i_cmp_f",
        }
    }
    pub const ALL: [Fun; 26] = [
        Fun::Exp,
        Fun::Log,
        Fun::Log2,
        Fun::Log10,
        Fun::Sin,
        Fun::Cos,
        Fun::Tan,
        Fun::Asin,
        Fun::Acos,
        Fun::Atan,
        Fun::Atan2,
        Fun::Pow,
        Fun::Fmod,
        Fun::Hypot,
        Fun::Norm2,
        Fun::Norm3,
        Fun::Norm4,
        Fun::PyMod,
        Fun::PyFloorDiv,
        Fun::IFloorDiv,
        Fun::IMod,
        Fun::IAddOv,
        Fun::ISubOv,
        Fun::IMulOv,
        Fun::IDivOv,
        Fun::ICmpF,
    ];
}

impl UnOp {
    pub fn signature(self) -> (Ty, Ty) {
        use Ty::*;
        use UnOp::*;
        match self {
            FNeg | FAbs | FSqrt | FFloor | FCeil | FTrunc | FNearest => (F64, F64),
            FIsNan | FIsInf | FIsFinite => (F64, Bool),
            IToF => (I64, F64),
            FToI => (F64, I64),
            INeg | IAbs => (I64, I64),
            BToI => (Bool, I64),
            Not => (Bool, Bool),
        }
    }
    pub const ALL: [UnOp; 16] = [
        UnOp::FNeg,
        UnOp::FAbs,
        UnOp::FSqrt,
        UnOp::FFloor,
        UnOp::FCeil,
        UnOp::FTrunc,
        UnOp::FNearest,
        UnOp::FIsNan,
        UnOp::FIsInf,
        UnOp::FIsFinite,
        UnOp::IToF,
        UnOp::FToI,
        UnOp::INeg,
        UnOp::IAbs,
        UnOp::BToI,
        UnOp::Not,
    ];
}

impl BinOp {
    pub fn signature(self) -> (Ty, Ty) {
        use BinOp::*;
        use Ty::*;
        match self {
            FAdd | FSub | FMul | FDiv | FCopysign => (F64, F64),
            FEq | FNe | FLt | FLe | FGt | FGe => (F64, Bool),
            IAdd | ISub | IMul => (I64, I64),
            IEq | INe | ILt | ILe | IGt | IGe => (I64, Bool),
            BAnd | BOr | BEq => (Bool, Bool),
        }
    }
    pub const ALL: [BinOp; 23] = [
        BinOp::FAdd,
        BinOp::FSub,
        BinOp::FMul,
        BinOp::FDiv,
        BinOp::FCopysign,
        BinOp::FEq,
        BinOp::FNe,
        BinOp::FLt,
        BinOp::FLe,
        BinOp::FGt,
        BinOp::FGe,
        BinOp::IAdd,
        BinOp::ISub,
        BinOp::IMul,
        BinOp::IEq,
        BinOp::INe,
        BinOp::ILt,
        BinOp::ILe,
        BinOp::IGt,
        BinOp::IGe,
        BinOp::BAnd,
        BinOp::BOr,
        BinOp::BEq,
    ];
}

/// Why a point raised. Only the verdict (Raised) reaches the planner; the kind is for
/// messages and audits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrKind {
    ZeroDivision,
    MathDomain,
    Overflow,
    /// e.g. ordering a complex number (from `negative ** fractional`).
    Type,
    /// A `raise` or failed `assert` in the source.
    Explicit,
    /// `int(nan)`, `round(nan)`.
    Value,
    /// An int result outside i64: Python would go on with a big int, this tier cannot.
    IntOverflow,
    /// The bounding box held a bool, or something else the guest rejects.
    BadBox,
}

impl ErrKind {
    pub const ALL: [ErrKind; 8] = [
        ErrKind::ZeroDivision,
        ErrKind::MathDomain,
        ErrKind::Overflow,
        ErrKind::Type,
        ErrKind::Explicit,
        ErrKind::Value,
        ErrKind::IntOverflow,
        ErrKind::BadBox,
    ];
    pub fn message(self) -> &'static str {
        match self {
            ErrKind::ZeroDivision => "ZeroDivisionError",
            ErrKind::MathDomain => "ValueError: math domain error",
            ErrKind::Overflow => "OverflowError",
            ErrKind::Type => "TypeError",
            ErrKind::Explicit => "an exception raised by the predicate",
            ErrKind::Value => "ValueError",
            ErrKind::IntOverflow => "an int outside 64 bits (not supported by the compiled tier)",
            ErrKind::BadBox => "the bounding box is not six int or float numbers",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Ret {
    /// Predicate: one Bool. Bounding box: six F64.
    Value(Vec<Expr>),
    /// Predicate only: the Python function returned something that is not a real bool.
    NotBool,
    Raise(ErrKind),
}

#[derive(Clone, Debug, PartialEq)]
pub enum Stmt {
    Set(Slot, Expr),
    If(Expr, Vec<Stmt>, Vec<Stmt>),
    /// A label for [`Stmt::Exit`] (unrolled `for` loops use it for break/continue).
    Block(Vec<Stmt>),
    /// Leave the n-th enclosing `Block` (0 = innermost).
    Exit(u32),
    Return(Ret),
}

/// One function: `params` F64 parameters in slots `0..params`, then the other locals.
/// Falling off the end returns None (a NotBool verdict; a Raise(BadBox) for a bbox).
#[derive(Clone, Debug, PartialEq)]
pub struct Func {
    pub params: u16,
    pub locals: Vec<Ty>,
    pub body: Vec<Stmt>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Module {
    /// `is_in_constraints_<object>` with `<object>` kept for messages and audits.
    pub object: String,
    pub predicate: Func,
    pub bbox: Option<Func>,
}

impl Module {
    /// The library functions the module calls (what its compiled form imports).
    pub fn funs_used(&self) -> Vec<Fun> {
        let mut seen = Vec::new();
        let funcs = std::iter::once(&self.predicate).chain(self.bbox.as_ref());
        for f in funcs {
            visit_stmts(&f.body, &mut |e| {
                if let Expr::Call(fun, _) = e {
                    if !seen.contains(fun) {
                        seen.push(*fun);
                    }
                }
            });
        }
        seen
    }
}

/// Calls `f` on every expression node under `stmts`.
pub fn visit_stmts(stmts: &[Stmt], f: &mut impl FnMut(&Expr)) {
    for s in stmts {
        match s {
            Stmt::Set(_, e) => visit_expr(e, f),
            Stmt::If(c, a, b) => {
                visit_expr(c, f);
                visit_stmts(a, f);
                visit_stmts(b, f);
            }
            Stmt::Block(b) => visit_stmts(b, f),
            Stmt::Exit(_) => {}
            Stmt::Return(Ret::Value(es)) => es.iter().for_each(|e| visit_expr(e, f)),
            Stmt::Return(_) => {}
        }
    }
}

pub fn visit_expr(e: &Expr, f: &mut impl FnMut(&Expr)) {
    f(e);
    match e {
        Expr::Un(_, a) => visit_expr(a, f),
        Expr::Bin(_, a, b) => {
            visit_expr(a, f);
            visit_expr(b, f);
        }
        Expr::Call(_, args) => args.iter().for_each(|a| visit_expr(a, f)),
        Expr::Select(c, a, b) => {
            visit_expr(c, f);
            visit_expr(a, f);
            visit_expr(b, f);
        }
        _ => {}
    }
}
