//! Builtins, `math` and the scalar numpy subset, each with CPython's (or numpy's) rules
//! for what raises: imports, the names and attributes they bind, and calls (the builtin
//! functions here, `math` and numpy in the submodules).

use ruff_python_ast::{self as ast, CmpOp, Stmt};
use stpr_ir::{BinOp, ErrKind, Expr, Stmt as IStmt, UnOp};

use crate::func::{as_int, FnLowering, Options};
use crate::value::{PyModule, PyTy, Scalar, Value};
use crate::{LowerResult, NotCompiled};

mod math;
mod numpy;

const TWO63: f64 = 9_223_372_036_854_775_808.0;

/// The names an import statement binds.
pub(crate) fn import<'a>(
    s: &Stmt,
    opts: &Options,
    line: u32,
) -> LowerResult<Vec<(String, Value<'a>)>> {
    let refuse = |reason: String| Err(NotCompiled { reason, line });
    let module = |name: &str| -> Result<PyModule, String> {
        match name {
            "math" => Ok(PyModule::Math),
            "numpy" if opts.numpy => Ok(PyModule::Numpy),
            "numpy.linalg" if opts.numpy => Ok(PyModule::Linalg),
            "numpy" | "numpy.linalg" => Err("numpy (turned off for this tier)".into()),
            other => Err(format!("import of {other}")),
        }
    };
    let mut out = Vec::new();
    match s {
        Stmt::Import(i) => {
            for a in &i.names {
                let full = a.name.id.as_str();
                let m = match module(full) {
                    Ok(m) => m,
                    Err(e) => return refuse(e),
                };
                match &a.asname {
                    Some(n) => out.push((n.id.as_str().to_owned(), Value::Module(m))),
                    // `import numpy.linalg` binds `numpy`.
                    None => out.push((
                        full.split('.').next().unwrap_or(full).to_owned(),
                        Value::Module(module(full.split('.').next().unwrap_or(full)).unwrap_or(m)),
                    )),
                }
            }
        }
        Stmt::ImportFrom(i) => {
            if i.level != 0 {
                return refuse("relative import".into());
            }
            let Some(mname) = &i.module else {
                return refuse("import from nothing".into());
            };
            let m = match module(mname.id.as_str()) {
                Ok(m) => m,
                Err(e) => return refuse(e),
            };
            for a in &i.names {
                let n = a.name.id.as_str();
                if n == "*" {
                    return refuse("from ... import *".into());
                }
                let v = module_attr(m, n);
                if let Value::Unsupported(_) = v {
                    return refuse(format!(
                        "{n} from {} is outside the compiled subset",
                        mname.id.as_str()
                    ));
                }
                out.push((
                    a.asname.as_ref().unwrap_or(&a.name).id.as_str().to_owned(),
                    v,
                ));
            }
        }
        _ => {}
    }
    Ok(out)
}

pub(crate) fn builtin<'a>(name: &str) -> Option<Value<'a>> {
    const NAMES: &[&str] = &[
        "abs",
        "min",
        "max",
        "round",
        "float",
        "int",
        "bool",
        "pow",
        "len",
        "sum",
        "range",
        "enumerate",
        "zip",
        "any",
        "all",
    ];
    if let Some(n) = NAMES.iter().find(|n| **n == name) {
        return Some(Value::Builtin(n));
    }
    const KNOWN: &[&str] = &[
        "print",
        "isinstance",
        "type",
        "list",
        "tuple",
        "dict",
        "set",
        "str",
        "map",
        "filter",
        "sorted",
        "reversed",
        "divmod",
        "complex",
        "open",
        "eval",
        "exec",
        "__import__",
        "getattr",
        "setattr",
        "globals",
        "locals",
        "vars",
        "iter",
        "next",
        "hash",
        "id",
        "input",
        "repr",
        "format",
        "object",
        "ValueError",
        "TypeError",
        "ZeroDivisionError",
        "Exception",
    ];
    KNOWN
        .contains(&name)
        .then(|| Value::Unsupported(format!("builtin {name}")))
}

fn module_attr<'a>(m: PyModule, attr: &str) -> Value<'a> {
    // numpy's pi, e, inf and nan are Python floats, not float64.
    let f = |v: f64| Value::Scalar(Scalar::new(PyTy::Float, Expr::F(v)));
    use std::f64::consts;
    match (m, attr) {
        (PyModule::Math | PyModule::Numpy, "pi") => f(consts::PI),
        (PyModule::Math | PyModule::Numpy, "e") => f(consts::E),
        (PyModule::Math, "tau") => f(consts::TAU),
        (PyModule::Math | PyModule::Numpy, "inf") => f(f64::INFINITY),
        (PyModule::Math | PyModule::Numpy, "nan") => f(f64::NAN),
        (PyModule::Numpy, "linalg") => Value::Module(PyModule::Linalg),
        _ => {
            let known: &[&'static str] = match m {
                PyModule::Math => &[
                    "math.sqrt",
                    "math.hypot",
                    "math.dist",
                    "math.atan2",
                    "math.atan",
                    "math.asin",
                    "math.acos",
                    "math.sin",
                    "math.cos",
                    "math.tan",
                    "math.exp",
                    "math.log",
                    "math.log10",
                    "math.log2",
                    "math.pow",
                    "math.fabs",
                    "math.floor",
                    "math.ceil",
                    "math.trunc",
                    "math.copysign",
                    "math.fmod",
                    "math.radians",
                    "math.degrees",
                    "math.isclose",
                    "math.isnan",
                    "math.isinf",
                    "math.isfinite",
                ],
                PyModule::Numpy => &[
                    "np.sqrt",
                    "np.abs",
                    "np.absolute",
                    "np.fabs",
                    "np.hypot",
                    "np.arctan2",
                    "np.sin",
                    "np.cos",
                    "np.tan",
                    "np.arcsin",
                    "np.arccos",
                    "np.arctan",
                    "np.exp",
                    "np.log",
                    "np.log10",
                    "np.log2",
                    "np.deg2rad",
                    "np.rad2deg",
                    "np.radians",
                    "np.degrees",
                    "np.clip",
                    "np.minimum",
                    "np.maximum",
                    "np.dot",
                    "np.array",
                    "np.asarray",
                    "np.float64",
                    "np.square",
                ],
                PyModule::Linalg => &["np.linalg.norm"],
            };
            match known.iter().find(|k| k.rsplit('.').next() == Some(attr)) {
                Some(k) => Value::Builtin(k),
                None => Value::Unsupported(format!(
                    "{}.{attr}",
                    match m {
                        PyModule::Math => "math",
                        PyModule::Numpy => "numpy",
                        PyModule::Linalg => "numpy.linalg",
                    }
                )),
            }
        }
    }
}

pub(crate) fn attribute<'a>(
    fx: &mut FnLowering<'a, '_>,
    base: Value<'a>,
    attr: &str,
) -> LowerResult<Value<'a>> {
    match base {
        Value::Module(m) => Ok(module_attr(m, attr)),
        Value::Dead => Ok(Value::Dead),
        other => fx.refuse(format!("attribute .{attr} of a {}", other.kind())),
    }
}

pub(crate) fn float_of_str<'a>(fx: &mut FnLowering<'a, '_>, s: &str) -> LowerResult<Value<'a>> {
    let t = s.trim().to_ascii_lowercase();
    let v = match t.as_str() {
        "inf" | "+inf" | "infinity" | "+infinity" => f64::INFINITY,
        "-inf" | "-infinity" => f64::NEG_INFINITY,
        "nan" | "+nan" | "-nan" => f64::NAN,
        _ => match t.parse::<f64>() {
            Ok(v) if !t.contains('_') => v,
            _ => return fx.refuse(format!("float({s:?})")),
        },
    };
    Ok(Value::Scalar(Scalar::new(PyTy::Float, Expr::F(v))))
}

fn bx(e: &Expr) -> Box<Expr> {
    Box::new(e.clone())
}
fn un(op: UnOp, e: &Expr) -> Expr {
    Expr::Un(op, bx(e))
}
fn bin(op: BinOp, a: &Expr, b: &Expr) -> Expr {
    Expr::Bin(op, bx(a), bx(b))
}
fn and(a: Expr, b: Expr) -> Expr {
    Expr::Bin(BinOp::BAnd, Box::new(a), Box::new(b))
}
fn or(a: Expr, b: Expr) -> Expr {
    Expr::Bin(BinOp::BOr, Box::new(a), Box::new(b))
}
fn lt(a: &Expr, v: f64) -> Expr {
    bin(BinOp::FLt, a, &Expr::F(v))
}
fn le(a: &Expr, v: f64) -> Expr {
    bin(BinOp::FLe, a, &Expr::F(v))
}

pub(crate) fn call<'a>(
    fx: &mut FnLowering<'a, '_>,
    name: &'static str,
    args: Vec<Value<'a>>,
    kw: Vec<(String, Value<'a>)>,
) -> LowerResult<Value<'a>> {
    if !kw.is_empty() && name != "math.isclose" {
        return fx.refuse(format!("keyword arguments to {name}"));
    }
    if let Some(rest) = name.strip_prefix("np.") {
        return numpy::numpy_call(fx, rest, args);
    }
    if let Some(rest) = name.strip_prefix("math.") {
        return math::math_call(fx, rest, args, kw);
    }
    match name {
        "abs" => {
            let [a] = one(fx, name, args)?;
            abs(fx, a)
        }
        "min" | "max" => min_max(fx, name == "max", args),
        "round" => {
            if args.len() != 1 {
                return fx.refuse("round() with ndigits".into());
            }
            let [a] = one(fx, name, args)?;
            let s = scalar(fx, a)?;
            if matches!(s.ty, PyTy::Int | PyTy::Bool) {
                return Ok(Value::Scalar(fx.val(PyTy::Int, as_int(&s))?));
            }
            to_int(fx, &s, UnOp::FNearest).map(Value::Scalar)
        }
        "float" => {
            if args.is_empty() {
                return Ok(Value::Scalar(Scalar::new(PyTy::Float, Expr::F(0.0))));
            }
            let [a] = one(fx, name, args)?;
            let s = scalar(fx, a)?;
            let f = fx.as_float(&s)?;
            Ok(Value::Scalar(Scalar {
                ty: PyTy::Float,
                ..f
            }))
        }
        "int" => {
            if args.is_empty() {
                return Ok(Value::Scalar(Scalar::new(PyTy::Int, Expr::I(0))));
            }
            let [a] = one(fx, name, args)?;
            let s = scalar(fx, a)?;
            if matches!(s.ty, PyTy::Int | PyTy::Bool) {
                return Ok(Value::Scalar(fx.val(PyTy::Int, as_int(&s))?));
            }
            to_int(fx, &s, UnOp::FTrunc).map(Value::Scalar)
        }
        "bool" => {
            if args.is_empty() {
                return Ok(Value::Scalar(Scalar::new(PyTy::Bool, Expr::B(false))));
            }
            let [a] = one(fx, name, args)?;
            let t = fx.truth(&a)?;
            Ok(Value::Scalar(fx.val(PyTy::Bool, t)?))
        }
        "pow" => {
            if args.len() != 2 {
                return fx.refuse("pow() with a modulus".into());
            }
            let mut it = args.into_iter();
            let (a, b) = (
                it.next().unwrap_or(Value::None),
                it.next().unwrap_or(Value::None),
            );
            fx.binop(ast::Operator::Pow, a, b)
        }
        "len" => {
            let [a] = one(fx, name, args)?;
            match a {
                Value::Tuple(items) | Value::List(items) => Ok(Value::Scalar(Scalar::new(
                    PyTy::Int,
                    Expr::I(items.len() as i64),
                ))),
                Value::Array(items) => Ok(Value::Scalar(Scalar::new(
                    PyTy::Int,
                    Expr::I(items.len() as i64),
                ))),
                _ => Ok(fx.raise_now(ErrKind::Type)),
            }
        }
        "sum" => {
            // CPython 3.11: `start + e0 + e1 + ...`, plain left-to-right addition (its
            // int and float fast paths give the same results; 3.12 compensates floats).
            let mut it = args.into_iter();
            let (Some(a), start, None) = (it.next(), it.next(), it.next()) else {
                return fx.refuse("sum() with other than one or two arguments".into());
            };
            let items = match a {
                Value::Tuple(items) | Value::List(items) => items,
                Value::Array(items) => items.into_iter().map(Value::Scalar).collect(),
                _ => return fx.refuse("sum() of something other than a literal sequence".into()),
            };
            let mut acc = start.unwrap_or(Value::Scalar(Scalar::new(PyTy::Int, Expr::I(0))));
            for it in items {
                acc = fx.binop(ast::Operator::Add, acc, it)?;
            }
            Ok(acc)
        }
        "any" | "all" => {
            let [a] = one(fx, name, args)?;
            let items: Vec<Value<'a>> = match a {
                Value::Tuple(items) | Value::List(items) => items,
                Value::Array(items) => items.into_iter().map(Value::Scalar).collect(),
                Value::Dead => return Ok(Value::Dead),
                _ => return Ok(fx.raise_now(ErrKind::Type)),
            };
            // The items exist already, so their truth values are pure: no short circuit.
            let any = name == "any";
            let mut acc = Expr::B(!any);
            for it in items {
                let t = fx.truth(&it)?;
                let op = if any { BinOp::BOr } else { BinOp::BAnd };
                acc = fx.val(PyTy::Bool, bin(op, &acc, &t))?.e;
            }
            Ok(Value::Scalar(Scalar::new(PyTy::Bool, acc)))
        }
        _ => fx.refuse(format!(
            "{name}() here (range/enumerate/zip only as a for loop's iterable)"
        )),
    }
}

fn one<'a, const N: usize>(
    fx: &mut FnLowering<'a, '_>,
    name: &str,
    args: Vec<Value<'a>>,
) -> LowerResult<[Value<'a>; N]> {
    let n = args.len();
    match <[Value<'a>; N]>::try_from(args) {
        Ok(a) => Ok(a),
        Err(_) => fx.refuse(format!("{name}() with {n} arguments")),
    }
}

fn scalar<'a>(fx: &mut FnLowering<'a, '_>, v: Value<'a>) -> LowerResult<Scalar> {
    match v {
        Value::Dead => Ok(Scalar::new(PyTy::Float, Expr::F(f64::NAN))),
        Value::Scalar(s) => {
            if s.cplx.is_some() {
                return fx.refuse("a possibly complex number passed to a function".into());
            }
            Ok(s)
        }
        other => fx.refuse(format!("a {} where a number is expected", other.kind())),
    }
}

fn abs<'a>(fx: &mut FnLowering<'a, '_>, a: Value<'a>) -> LowerResult<Value<'a>> {
    if let Value::Array(items) = a {
        let mut out = Vec::new();
        for s in items {
            let mut r = fx.val(s.ty, un(UnOp::FAbs, &s.e))?;
            r.nonneg = true;
            out.push(r);
        }
        return Ok(Value::Array(out));
    }
    let s = scalar(fx, a)?;
    match s.ty {
        PyTy::Int | PyTy::Bool => {
            let i = as_int(&s);
            fx.check(
                bin(BinOp::IEq, &i, &Expr::I(i64::MIN)),
                ErrKind::IntOverflow,
            );
            let mut r = fx.val(PyTy::Int, un(UnOp::IAbs, &i))?;
            r.nonneg = true;
            Ok(Value::Scalar(r))
        }
        PyTy::Float | PyTy::NpFloat => {
            let mut r = fx.val(s.ty, un(UnOp::FAbs, &s.e))?;
            r.nonneg = true;
            Ok(Value::Scalar(r))
        }
        PyTy::NpBool => fx.refuse("abs of a numpy bool".into()),
    }
}

/// `int(x)`, `round(x)`, `math.floor(x)`...: float to int, with Python's errors for
/// nan and inf, and this tier's limit of 64 bits.
fn to_int(fx: &mut FnLowering<'_, '_>, s: &Scalar, round: UnOp) -> LowerResult<Scalar> {
    let f = fx.as_float(s)?;
    fx.check(un(UnOp::FIsNan, &f.e), ErrKind::Value);
    fx.check(un(UnOp::FIsInf, &f.e), ErrKind::Overflow);
    let r = fx.val(PyTy::Float, un(round, &f.e))?;
    let big = or(bin(BinOp::FGe, &r.e, &Expr::F(TWO63)), lt(&r.e, -TWO63));
    fx.check(big, ErrKind::IntOverflow);
    fx.val(PyTy::Int, un(UnOp::FToI, &r.e))
}

/// Python's min/max: the first item wins ties and NaN comparisons (`max(nan, 1)` is nan,
/// `max(1, nan)` is 1), by repeated `<`/`>`.
fn min_max<'a>(
    fx: &mut FnLowering<'a, '_>,
    is_max: bool,
    args: Vec<Value<'a>>,
) -> LowerResult<Value<'a>> {
    let items = match args.len() {
        0 => return Ok(fx.raise_now(ErrKind::Type)),
        1 => match args.into_iter().next() {
            Some(Value::Tuple(items) | Value::List(items)) => items,
            _ => return fx.refuse("min/max of one argument that is not a literal sequence".into()),
        },
        _ => args,
    };
    if items.is_empty() {
        return Ok(fx.raise_now(ErrKind::Value));
    }
    let mut scalars = Vec::new();
    for it in items {
        scalars.push(scalar(fx, it)?);
    }
    let ty = unify_minmax(fx, &scalars)?;
    let mut best = scalars[0].clone();
    for s in &scalars[1..] {
        let op = if is_max { CmpOp::Gt } else { CmpOp::Lt };
        let (c, cty) = fx.cmp(op, &Value::Scalar(s.clone()), &Value::Scalar(best.clone()))?;
        let _ = cty;
        let e = Expr::Select(Box::new(c), bx(&s.e), bx(&best.e));
        // max: a non-NaN constant >= 0 bounds the result from below (a NaN `best`
        // stays, which is nonneg too); min needs both.
        let nonneg = if is_max {
            best.nonneg || s.const_f64().is_some_and(|v| v >= 0.0)
        } else {
            best.nonneg && s.nonneg
        };
        best = fx.val(ty, e)?;
        best.nonneg = nonneg;
    }
    Ok(Value::Scalar(best))
}

/// min/max return one of their arguments unchanged, so a mix of ints and floats has a
/// type decided at run time (`max(0, y)` is the int 0 where `y <= 0`, and `-0` is not
/// `-0.0`, `0 ** 1100` is not a float overflow): such mixes stay on the interpreter.
pub(crate) fn unify_minmax(fx: &mut FnLowering<'_, '_>, items: &[Scalar]) -> LowerResult<PyTy> {
    let first = items[0].ty;
    if items.iter().all(|s| s.ty == first) {
        return Ok(first);
    }
    if items
        .iter()
        .any(|s| matches!(s.ty, PyTy::NpFloat | PyTy::NpBool))
    {
        return fx.refuse("min/max mixing numpy and Python numbers".into());
    }
    let a = |n: &str| {
        let article = if n.starts_with(['a', 'e', 'i', 'o', 'u']) {
            "an"
        } else {
            "a"
        };
        format!("{article} {n}")
    };
    let other = items
        .iter()
        .find(|s| s.ty != first)
        .map_or("", |s| s.ty.name());
    fx.refuse(format!(
        "min/max mixing {} and {} (Python returns whichever wins, so the type is known \
         only at run time; write float literals such as 0.0)",
        a(first.name()),
        a(other)
    ))
}

#[allow(dead_code)]
fn unused(_: IStmt) {}
