//! numpy's scalar functions and short literal arrays: float64 results, IEEE
//! everywhere (inf/nan instead of exceptions).

use stpr_ir::{BinOp, ErrKind, Expr, Fun, UnOp};

use super::{bin, bx, one, or, scalar, un};
use crate::func::{fold, FnLowering};
use crate::value::{PyTy, Scalar, Value};
use crate::LowerResult;

/// numpy's scalar functions: results are numpy.float64, nothing raises (nan/inf).
pub(super) fn numpy_call<'a>(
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
