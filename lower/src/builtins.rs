//! Builtins, `math` and the scalar numpy subset, each with CPython's (or numpy's) rules
//! for what raises.

use ruff_python_ast::{self as ast, CmpOp, Stmt};
use stpr_ir::{BinOp, ErrKind, Expr, Fun, Stmt as IStmt, UnOp};

use crate::func::{as_int, fold, FnLowering, Options};
use crate::value::{PyModule, PyTy, Scalar, Value};
use crate::{LowerResult, NotCompiled};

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
        return numpy_call(fx, rest, args);
    }
    if let Some(rest) = name.strip_prefix("math.") {
        return math_call(fx, rest, args, kw);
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

/// A float argument of a `math` function: ints convert, a complex raises TypeError.
fn farg<'a>(fx: &mut FnLowering<'a, '_>, v: Value<'a>) -> LowerResult<Scalar> {
    match v {
        Value::Scalar(s) => {
            if s.ty == PyTy::NpBool {
                return fx.refuse("a numpy bool passed to math".into());
            }
            if let Some(c) = &s.cplx {
                fx.check(c.clone(), ErrKind::Type);
            }
            let mut f = fx.as_float(&Scalar { cplx: None, ..s })?;
            f.ty = PyTy::Float;
            Ok(f)
        }
        Value::Dead => Ok(Scalar::new(PyTy::Float, Expr::F(f64::NAN))),
        Value::None | Value::Tuple(_) | Value::List(_) => {
            fx.raise_now(ErrKind::Type);
            Ok(Scalar::new(PyTy::Float, Expr::F(f64::NAN)))
        }
        other => fx.refuse(format!("a {} passed to math", other.kind())),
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

fn flt(fx: &mut FnLowering<'_, '_>, e: Expr) -> LowerResult<Value<'static>> {
    Ok(Value::Scalar(fx.val(PyTy::Float, e)?))
}

fn math_call<'a>(
    fx: &mut FnLowering<'a, '_>,
    f: &str,
    args: Vec<Value<'a>>,
    kw: Vec<(String, Value<'a>)>,
) -> LowerResult<Value<'a>> {
    if f == "isclose" {
        return isclose(fx, args, kw);
    }
    if f == "hypot" {
        let mut v = Vec::new();
        for a in args {
            v.push(farg(fx, a)?.e);
        }
        return norm(fx, v);
    }
    if f == "dist" {
        let mut it = args.into_iter();
        let (Some(Value::Tuple(p) | Value::List(p)), Some(Value::Tuple(q) | Value::List(q)), None) =
            (it.next(), it.next(), it.next())
        else {
            return fx.refuse("math.dist of something other than two literal sequences".into());
        };
        if p.len() != q.len() {
            return Ok(fx.raise_now(ErrKind::Value));
        }
        let mut d = Vec::new();
        for (a, b) in p.into_iter().zip(q) {
            let (a, b) = (farg(fx, a)?, farg(fx, b)?);
            d.push(fx.val(PyTy::Float, bin(BinOp::FSub, &a.e, &b.e))?.e);
        }
        return norm(fx, d);
    }
    if matches!(f, "floor" | "ceil" | "trunc") && args.len() == 1 {
        // int.__floor__/__ceil__/__trunc__: the int itself (a bool gives its int), even
        // beyond 2**53 where a float could not hold it.
        if let Value::Scalar(s) = &args[0] {
            if s.cplx.is_none() && matches!(s.ty, PyTy::Int | PyTy::Bool) {
                return Ok(Value::Scalar(fx.val(PyTy::Int, as_int(s))?));
            }
        }
    }
    let mut fa = Vec::new();
    for a in args {
        fa.push(farg(fx, a)?);
    }
    let n = fa.len();
    let want = match f {
        "atan2" | "pow" | "copysign" | "fmod" => 2,
        "log" if n == 2 => 2,
        _ => 1,
    };
    if n != want {
        return Ok(fx.raise_now(ErrKind::Type));
    }
    let x = fa[0].e.clone();
    let y = fa.get(1).map(|s| s.e.clone()).unwrap_or(Expr::F(0.0));
    let call = |fun: Fun, a: Vec<Expr>| Expr::Call(fun, a);
    let dom = ErrKind::MathDomain;
    match f {
        "sqrt" => {
            fx.check(lt(&x, 0.0), dom);
            let mut r = fx.val(PyTy::Float, un(UnOp::FSqrt, &x))?;
            r.nonneg = true;
            Ok(Value::Scalar(r))
        }
        "exp" => {
            let r = fx.val(PyTy::Float, call(Fun::Exp, vec![x.clone()]))?;
            fx.check(
                and(un(UnOp::FIsInf, &r.e), un(UnOp::FIsFinite, &x)),
                ErrKind::Overflow,
            );
            Ok(Value::Scalar(Scalar { nonneg: true, ..r }))
        }
        "log" | "log2" | "log10" => {
            fx.check(le(&x, 0.0), dom);
            let fun = match f {
                "log2" => Fun::Log2,
                "log10" => Fun::Log10,
                _ => Fun::Log,
            };
            if n == 1 {
                return flt(fx, call(fun, vec![x]));
            }
            fx.check(le(&y, 0.0), dom);
            let num = fx.val(PyTy::Float, call(Fun::Log, vec![x]))?;
            let den = fx.val(PyTy::Float, call(Fun::Log, vec![y]))?;
            fx.check(
                bin(BinOp::FEq, &den.e, &Expr::F(0.0)),
                ErrKind::ZeroDivision,
            );
            flt(fx, bin(BinOp::FDiv, &num.e, &den.e))
        }
        "sin" | "cos" | "tan" => {
            fx.check(un(UnOp::FIsInf, &x), dom);
            let fun = match f {
                "sin" => Fun::Sin,
                "cos" => Fun::Cos,
                _ => Fun::Tan,
            };
            flt(fx, call(fun, vec![x]))
        }
        "asin" | "acos" => {
            fx.check(bin(BinOp::FGt, &un(UnOp::FAbs, &x), &Expr::F(1.0)), dom);
            flt(
                fx,
                call(if f == "asin" { Fun::Asin } else { Fun::Acos }, vec![x]),
            )
        }
        "atan" => flt(fx, call(Fun::Atan, vec![x])),
        "atan2" => flt(fx, call(Fun::Atan2, vec![x, y])),
        "pow" => {
            // CPython's math_pow: from finite operands, a NaN result (negative ** non-
            // integer) or an infinite one from a zero base is EDOM (ValueError); any
            // other infinite result is ERANGE (OverflowError). Non-finite operands
            // follow C99 and never raise.
            let r = fx.val(PyTy::Float, call(Fun::Pow, vec![x.clone(), y.clone()]))?;
            let both_finite = and(un(UnOp::FIsFinite, &x), un(UnOp::FIsFinite, &y));
            let zero = bin(BinOp::FEq, &x, &Expr::F(0.0));
            let inf = un(UnOp::FIsInf, &r.e);
            let domain = or(un(UnOp::FIsNan, &r.e), and(inf.clone(), zero.clone()));
            fx.check(and(both_finite.clone(), domain), dom);
            let range = and(inf, un(UnOp::Not, &zero));
            fx.check(and(both_finite, range), ErrKind::Overflow);
            Ok(Value::Scalar(r))
        }
        "fabs" => Ok(Value::Scalar(Scalar {
            nonneg: true,
            ..fx.val(PyTy::Float, un(UnOp::FAbs, &x))?
        })),
        "floor" | "ceil" | "trunc" => {
            let op = match f {
                "floor" => UnOp::FFloor,
                "ceil" => UnOp::FCeil,
                _ => UnOp::FTrunc,
            };
            to_int(fx, &fa[0], op).map(Value::Scalar)
        }
        "copysign" => flt(fx, bin(BinOp::FCopysign, &x, &y)),
        "fmod" => {
            let bad = and(
                or(bin(BinOp::FEq, &y, &Expr::F(0.0)), un(UnOp::FIsInf, &x)),
                and(
                    un(UnOp::Not, &un(UnOp::FIsNan, &x)),
                    un(UnOp::Not, &un(UnOp::FIsNan, &y)),
                ),
            );
            fx.check(bad, dom);
            flt(fx, call(Fun::Fmod, vec![x, y]))
        }
        "radians" => flt(
            fx,
            bin(BinOp::FMul, &x, &Expr::F(std::f64::consts::PI / 180.0)),
        ),
        "degrees" => flt(
            fx,
            bin(BinOp::FMul, &x, &Expr::F(180.0 / std::f64::consts::PI)),
        ),
        "isnan" => Ok(Value::Scalar(fx.val(PyTy::Bool, un(UnOp::FIsNan, &x))?)),
        "isinf" => Ok(Value::Scalar(fx.val(PyTy::Bool, un(UnOp::FIsInf, &x))?)),
        "isfinite" => Ok(Value::Scalar(fx.val(PyTy::Bool, un(UnOp::FIsFinite, &x))?)),
        _ => fx.refuse(format!("math.{f}")),
    }
}

/// CPython's `vector_norm` for math.hypot / math.dist.
fn norm(fx: &mut FnLowering<'_, '_>, v: Vec<Expr>) -> LowerResult<Value<'static>> {
    let e = match v.len() {
        0 => Expr::F(0.0),
        1 => un(UnOp::FAbs, &v[0]),
        2 => Expr::Call(Fun::Norm2, v),
        3 => Expr::Call(Fun::Norm3, v),
        4 => Expr::Call(Fun::Norm4, v),
        _ => return fx.refuse("hypot/dist of more than 4 coordinates".into()),
    };
    Ok(Value::Scalar(Scalar {
        nonneg: true,
        ..fx.val(PyTy::Float, e)?
    }))
}

fn isclose<'a>(
    fx: &mut FnLowering<'a, '_>,
    args: Vec<Value<'a>>,
    kw: Vec<(String, Value<'a>)>,
) -> LowerResult<Value<'a>> {
    if args.len() != 2 {
        return Ok(fx.raise_now(ErrKind::Type));
    }
    let mut rel = 1e-9;
    let mut abs_tol = 0.0;
    for (k, v) in kw {
        let Value::Scalar(s) = v else {
            return fx.refuse("isclose tolerance that is not a number".into());
        };
        let Some(c) = s.const_f64() else {
            return fx.refuse("isclose tolerance that is not a constant".into());
        };
        match k.as_str() {
            "rel_tol" => rel = c,
            "abs_tol" => abs_tol = c,
            _ => return Ok(fx.raise_now(ErrKind::Type)),
        }
    }
    if rel < 0.0 || abs_tol < 0.0 {
        return Ok(fx.raise_now(ErrKind::Value));
    }
    let mut it = args.into_iter();
    let a = farg(fx, it.next().unwrap_or(Value::None))?.e;
    let b = farg(fx, it.next().unwrap_or(Value::None))?.e;
    let diff = fx
        .val(PyTy::Float, un(UnOp::FAbs, &bin(BinOp::FSub, &b, &a)))?
        .e;
    let within = or(
        or(
            bin(
                BinOp::FLe,
                &diff,
                &un(UnOp::FAbs, &bin(BinOp::FMul, &Expr::F(rel), &b)),
            ),
            bin(
                BinOp::FLe,
                &diff,
                &un(UnOp::FAbs, &bin(BinOp::FMul, &Expr::F(rel), &a)),
            ),
        ),
        bin(BinOp::FLe, &diff, &Expr::F(abs_tol)),
    );
    let inf = or(un(UnOp::FIsInf, &a), un(UnOp::FIsInf, &b));
    let e = Expr::Select(
        Box::new(bin(BinOp::FEq, &a, &b)),
        Box::new(Expr::B(true)),
        Box::new(and(un(UnOp::Not, &inf), within)),
    );
    Ok(Value::Scalar(fx.val(PyTy::Bool, e)?))
}

/// numpy's scalar functions: results are numpy.float64, nothing raises (nan/inf).
fn numpy_call<'a>(
    fx: &mut FnLowering<'a, '_>,
    f: &str,
    args: Vec<Value<'a>>,
) -> LowerResult<Value<'a>> {
    match f {
        "array" | "asarray" => {
            let [a] = one(fx, f, args)?;
            let (Value::Tuple(items) | Value::List(items)) = a else {
                return fx.refuse("np.array of something other than a literal sequence".into());
            };
            if items.len() < 2 || items.len() > 4 {
                return fx.refuse("np.array of other than 2 to 4 numbers".into());
            }
            let mut out = Vec::new();
            for it in items {
                let s = np_arg(fx, it)?;
                out.push(s);
            }
            return Ok(Value::Array(out));
        }
        "dot" => {
            let [a, b] = one(fx, f, args)?;
            let (p, q) = (np_vec(fx, a)?, np_vec(fx, b)?);
            if p.len() != q.len() {
                return Ok(fx.raise_now(ErrKind::Value));
            }
            return dot(fx, &p, &q).map(Value::Scalar);
        }
        _ => {}
    }
    if f == "linalg.norm" {
        let [a] = one(fx, f, args)?;
        let v = np_vec(fx, a)?;
        let d = dot(fx, &v, &v)?;
        let r = fx.val(PyTy::NpFloat, un(UnOp::FSqrt, &d.e))?;
        return Ok(Value::Scalar(Scalar { nonneg: true, ..r }));
    }
    // Elementwise over arrays, scalar otherwise.
    if let Some(Value::Array(_)) = args.first() {
        if args.len() == 1 {
            let Some(Value::Array(items)) = args.into_iter().next() else {
                unreachable!()
            };
            let mut out = Vec::new();
            for s in items {
                match np_scalar(fx, f, vec![s])? {
                    Value::Scalar(r) => out.push(r),
                    _ => return fx.refuse(format!("np.{f} of an array")),
                }
            }
            return Ok(Value::Array(out));
        }
        return fx.refuse(format!("np.{f} of arrays"));
    }
    let mut s = Vec::new();
    for a in args {
        s.push(np_arg(fx, a)?);
    }
    np_scalar(fx, f, s)
}

fn np_scalar<'a>(fx: &mut FnLowering<'a, '_>, f: &str, a: Vec<Scalar>) -> LowerResult<Value<'a>> {
    let n = a.len();
    let want = match f {
        "hypot" | "arctan2" | "minimum" | "maximum" => 2,
        "clip" => 3,
        _ => 1,
    };
    if n != want {
        return fx.refuse(format!("np.{f} with {n} arguments"));
    }
    let x = a[0].e.clone();
    let c1 = |fun: Fun| Expr::Call(fun, vec![x.clone()]);
    let np = |fx: &mut FnLowering<'a, '_>, e: Expr, nonneg: bool| -> LowerResult<Value<'a>> {
        let mut s = fx.val(PyTy::NpFloat, e)?;
        s.nonneg = nonneg;
        Ok(Value::Scalar(s))
    };
    let max = |p: &Expr, q: &Expr| {
        Expr::Select(
            Box::new(or(bin(BinOp::FGe, p, q), un(UnOp::FIsNan, p))),
            bx(p),
            bx(q),
        )
    };
    let min = |p: &Expr, q: &Expr| {
        Expr::Select(
            Box::new(or(bin(BinOp::FLe, p, q), un(UnOp::FIsNan, p))),
            bx(p),
            bx(q),
        )
    };
    match f {
        "sqrt" => np(fx, un(UnOp::FSqrt, &x), true),
        "abs" | "absolute" | "fabs" => np(fx, un(UnOp::FAbs, &x), true),
        "square" => np(fx, bin(BinOp::FMul, &x, &x), true),
        "exp" => np(fx, c1(Fun::Exp), true),
        "log" => np(fx, c1(Fun::Log), false),
        "log2" => np(fx, c1(Fun::Log2), false),
        "log10" => np(fx, c1(Fun::Log10), false),
        "sin" => np(fx, c1(Fun::Sin), false),
        "cos" => np(fx, c1(Fun::Cos), false),
        "tan" => np(fx, c1(Fun::Tan), false),
        "arcsin" => np(fx, c1(Fun::Asin), false),
        "arccos" => np(fx, c1(Fun::Acos), false),
        "arctan" => np(fx, c1(Fun::Atan), false),
        "deg2rad" | "radians" => np(
            fx,
            bin(BinOp::FMul, &x, &Expr::F(std::f64::consts::PI / 180.0)),
            false,
        ),
        "rad2deg" | "degrees" => np(
            fx,
            bin(BinOp::FMul, &x, &Expr::F(180.0 / std::f64::consts::PI)),
            false,
        ),
        "float64" => np(fx, x, a[0].nonneg),
        "hypot" => np(fx, Expr::Call(Fun::Hypot, vec![x, a[1].e.clone()]), true),
        "arctan2" => np(fx, Expr::Call(Fun::Atan2, vec![x, a[1].e.clone()]), false),
        "maximum" => np(fx, max(&x, &a[1].e), false),
        "minimum" => np(fx, min(&x, &a[1].e), false),
        "clip" => {
            let lo = fx.val(PyTy::NpFloat, max(&x, &a[1].e))?;
            np(fx, min(&lo.e, &a[2].e), false)
        }
        _ => fx.refuse(format!("np.{f}")),
    }
}

/// A numpy function's scalar argument as float64 (numpy converts ints and bools).
fn np_arg<'a>(fx: &mut FnLowering<'a, '_>, v: Value<'a>) -> LowerResult<Scalar> {
    let s = scalar(fx, v)?;
    if s.ty == PyTy::NpBool {
        return fx.refuse("a numpy bool as a number".into());
    }
    let f = fx.as_float(&s)?;
    Ok(Scalar {
        ty: PyTy::NpFloat,
        ..f
    })
}

fn np_vec<'a>(fx: &mut FnLowering<'a, '_>, v: Value<'a>) -> LowerResult<Vec<Scalar>> {
    match v {
        Value::Array(items) => Ok(items),
        Value::Tuple(items) | Value::List(items) => {
            items.into_iter().map(|i| np_arg(fx, i)).collect()
        }
        other => fx.refuse(format!("a {} where numpy expects a vector", other.kind())),
    }
}

/// `np.dot` of short vectors: products summed left to right (numpy's BLAS-free path
/// for tiny vectors; checked against numpy in the differential tests).
fn dot(fx: &mut FnLowering<'_, '_>, p: &[Scalar], q: &[Scalar]) -> LowerResult<Scalar> {
    let mut acc: Option<Expr> = None;
    for (a, b) in p.iter().zip(q) {
        let m = bin(BinOp::FMul, &a.e, &b.e);
        acc = Some(match acc {
            None => m,
            Some(s) => Expr::Bin(BinOp::FAdd, Box::new(s), Box::new(m)),
        });
    }
    let sq = p.iter().zip(q).all(|(a, b)| a.e.same(&b.e));
    let mut s = fx.val(PyTy::NpFloat, fold(acc.unwrap_or(Expr::F(0.0))))?;
    s.nonneg = sq;
    Ok(s)
}

#[allow(dead_code)]
fn unused(_: IStmt) {}
