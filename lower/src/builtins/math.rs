//! The `math` module's functions, with CPython's rules for what raises (domain errors,
//! overflow, a complex argument).

use stpr_ir::{BinOp, ErrKind, Expr, Fun, UnOp};

use super::{and, bin, le, lt, or, to_int, un};
use crate::func::{as_int, FnLowering};
use crate::value::{PyTy, Scalar, Value};
use crate::LowerResult;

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

fn flt(fx: &mut FnLowering<'_, '_>, e: Expr) -> LowerResult<Value<'static>> {
    Ok(Value::Scalar(fx.val(PyTy::Float, e)?))
}

pub(super) fn math_call<'a>(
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
