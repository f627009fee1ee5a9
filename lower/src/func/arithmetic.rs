//! Arithmetic with Python's (or numpy's) rules for each type: int overflow and
//! division, float exceptions and `**`, numpy float64, bitwise `&`/`|` on bools, and
//! the folding of constant IR expressions.

use ruff_python_ast::Operator;
use stpr_ir::{BinOp, ErrKind, Expr, Fun, UnOp};

use super::FnLowering;
use crate::value::{PyTy, Scalar, Value};
use crate::LowerResult;

const TWO53: f64 = 9_007_199_254_740_992.0;

impl<'a, 'g> FnLowering<'a, 'g> {
    pub fn binop(&mut self, op: Operator, l: Value<'a>, r: Value<'a>) -> LowerResult<Value<'a>> {
        match (l, r) {
            (Value::Dead, _) | (_, Value::Dead) => Ok(Value::Dead),
            (Value::Scalar(a), Value::Scalar(b)) => {
                Ok(Value::Scalar(self.scalar_binop(op, &a, &b)?))
            }
            (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
                let mut out = Vec::new();
                for (x, y) in a.iter().zip(&b) {
                    out.push(self.scalar_binop(op, x, y)?);
                }
                Ok(Value::Array(out))
            }
            (Value::Array(a), Value::Scalar(b)) => {
                let mut out = Vec::new();
                for x in &a {
                    out.push(self.scalar_binop(op, x, &to_np(&b))?);
                }
                Ok(Value::Array(out))
            }
            (Value::Scalar(a), Value::Array(b)) => {
                let mut out = Vec::new();
                for y in &b {
                    out.push(self.scalar_binop(op, &to_np(&a), y)?);
                }
                Ok(Value::Array(out))
            }
            (Value::Tuple(a), Value::Tuple(b)) if op == Operator::Add => {
                Ok(Value::Tuple(a.into_iter().chain(b).collect()))
            }
            (Value::List(a), Value::List(b)) if op == Operator::Add => {
                Ok(Value::List(a.into_iter().chain(b).collect()))
            }
            // "can only concatenate tuple (not "list") to tuple", and the reverse.
            (Value::Tuple(_), Value::List(_)) | (Value::List(_), Value::Tuple(_))
                if op == Operator::Add =>
            {
                Ok(self.raise_now(ErrKind::Type))
            }
            (Value::None, _) | (_, Value::None) => Ok(self.raise_now(ErrKind::Type)),
            (l, r) => self.refuse(format!(
                "operator {} on a {} and a {}",
                op.as_str(),
                l.kind(),
                r.kind()
            )),
        }
    }

    pub fn scalar_binop(&mut self, op: Operator, a: &Scalar, b: &Scalar) -> LowerResult<Scalar> {
        // `&` and `|` first: on numpy bools they are the usual way to join conditions.
        if matches!(op, Operator::BitAnd | Operator::BitOr | Operator::BitXor) {
            return self.bitwise(op, a, b);
        }
        if a.ty == PyTy::NpBool || b.ty == PyTy::NpBool {
            return self.refuse("arithmetic on numpy bools".into());
        }
        let int_like = |s: &Scalar| matches!(s.ty, PyTy::Int | PyTy::Bool);
        if int_like(a) && int_like(b) {
            return self.int_binop(op, as_int(a), as_int(b));
        }
        let np = a.ty == PyTy::NpFloat || b.ty == PyTy::NpFloat;
        let fa = self.as_float(a)?;
        let fb = self.as_float(b)?;
        let cplx = or_flags(&a.cplx, &b.cplx);
        if let Some(c) = &cplx {
            match op {
                // complex has no // or %: TypeError, before any ZeroDivisionError.
                Operator::FloorDiv | Operator::Mod => {
                    self.check(c.clone(), ErrKind::Type);
                    let mut r = self.float_binop(op, &fa, &fb, a, b)?;
                    r.cplx = None;
                    return Ok(r);
                }
                // complex ** raises its own errors (OverflowError "complex
                // exponentiation", ZeroDivisionError for a zero base).
                Operator::Pow => {
                    return self.refuse("** with a possibly complex operand".into());
                }
                // A complex divisor whose parts underflowed to 0 is a ZeroDivisionError.
                Operator::Div if b.cplx.is_some() => {
                    return self.refuse("division by a possibly complex number".into());
                }
                _ => {}
            }
        }
        let mut r = if np {
            self.np_binop(op, &fa, &fb)?
        } else {
            self.float_binop(op, &fa, &fb, a, b)?
        };
        if let Some(c) = cplx {
            r.cplx = Some(match r.cplx.take() {
                Some(d) => {
                    self.val(PyTy::Bool, Expr::Bin(BinOp::BOr, Box::new(c), Box::new(d)))?
                        .e
                }
                None => c,
            });
        }
        Ok(r)
    }

    fn bitwise(&mut self, op: Operator, a: &Scalar, b: &Scalar) -> LowerResult<Scalar> {
        let bop = match op {
            Operator::BitAnd => BinOp::BAnd,
            Operator::BitOr => BinOp::BOr,
            _ => return self.refuse("^ operator".into()),
        };
        match (a.ty, b.ty) {
            (PyTy::Bool, PyTy::Bool) => self.val(
                PyTy::Bool,
                Expr::Bin(bop, Box::new(a.e.clone()), Box::new(b.e.clone())),
            ),
            (PyTy::NpBool | PyTy::Bool, PyTy::NpBool | PyTy::Bool) => self.val(
                PyTy::NpBool,
                Expr::Bin(bop, Box::new(a.e.clone()), Box::new(b.e.clone())),
            ),
            _ => self.refuse(format!(
                "bitwise {} on a {} and a {}",
                op.as_str(),
                a.ty.name(),
                b.ty.name()
            )),
        }
    }

    /// An int-like or float scalar as an IR F64 (Python's float(int), exact to 2^53,
    /// correctly rounded beyond).
    pub fn as_float(&mut self, s: &Scalar) -> LowerResult<Scalar> {
        match s.ty {
            PyTy::Float | PyTy::NpFloat => Ok(s.clone()),
            PyTy::Int | PyTy::Bool => {
                let mut f = self.val(PyTy::Float, Expr::Un(UnOp::IToF, Box::new(as_int(s))))?;
                f.nonneg = s.nonneg;
                Ok(f)
            }
            PyTy::NpBool => self.refuse("a numpy bool used as a number".into()),
        }
    }

    fn int_binop(&mut self, op: Operator, a: Expr, b: Expr) -> LowerResult<Scalar> {
        let bx = |e: &Expr| Box::new(e.clone());
        let zero = Expr::Bin(BinOp::IEq, bx(&b), Box::new(Expr::I(0)));
        match op {
            Operator::Add | Operator::Sub | Operator::Mult => {
                let (iop, ov) = match op {
                    Operator::Add => (BinOp::IAdd, Fun::IAddOv),
                    Operator::Sub => (BinOp::ISub, Fun::ISubOv),
                    _ => (BinOp::IMul, Fun::IMulOv),
                };
                self.check(
                    Expr::Call(ov, vec![a.clone(), b.clone()]),
                    ErrKind::IntOverflow,
                );
                self.val(PyTy::Int, Expr::Bin(iop, bx(&a), bx(&b)))
            }
            Operator::FloorDiv | Operator::Mod => {
                self.check(zero, ErrKind::ZeroDivision);
                self.check(
                    Expr::Call(Fun::IDivOv, vec![a.clone(), b.clone()]),
                    ErrKind::IntOverflow,
                );
                let f = if op == Operator::Mod {
                    Fun::IMod
                } else {
                    Fun::IFloorDiv
                };
                self.val(PyTy::Int, Expr::Call(f, vec![a, b]))
            }
            Operator::Div => {
                self.check(zero, ErrKind::ZeroDivision);
                // int / int is correctly rounded in Python; float division of the
                // converted operands is too while both convert exactly (below 2**53:
                // 2**53 + 1 converts to 2**53, which is not above it).
                for v in [&a, &b] {
                    let big = Expr::Bin(
                        BinOp::FGe,
                        Box::new(Expr::Un(UnOp::FAbs, Box::new(Expr::Un(UnOp::IToF, bx(v))))),
                        Box::new(Expr::F(TWO53)),
                    );
                    self.check(big, ErrKind::IntOverflow);
                }
                let fa = Expr::Un(UnOp::IToF, bx(&a));
                let fb = Expr::Un(UnOp::IToF, bx(&b));
                self.val(
                    PyTy::Float,
                    Expr::Bin(BinOp::FDiv, Box::new(fa), Box::new(fb)),
                )
            }
            Operator::Pow => self.int_pow(a, b),
            _ => self.refuse(format!("int operator {}", op.as_str())),
        }
    }

    fn int_pow(&mut self, a: Expr, b: Expr) -> LowerResult<Scalar> {
        let Expr::I(k) = fold(b.clone()) else {
            return self.refuse("int ** int with an exponent that is not a constant".into());
        };
        if k < 0 {
            // Python: int ** negative int is float ** float.
            let fa = self.val(PyTy::Float, Expr::Un(UnOp::IToF, Box::new(a)))?;
            let fb = Scalar::new(PyTy::Float, Expr::F(k as f64));
            let ia = Scalar::new(PyTy::Int, Expr::I(0));
            return self.float_binop(
                Operator::Pow,
                &fa,
                &fb,
                &ia,
                &Scalar::new(PyTy::Int, Expr::I(k)),
            );
        }
        if let Expr::I(base) = fold(a.clone()) {
            return match u32::try_from(k).ok().and_then(|k| base.checked_pow(k)) {
                Some(v) => Ok(Scalar::new(PyTy::Int, Expr::I(v))),
                None => self.refuse("an int power beyond 64 bits".into()),
            };
        }
        if k > 16 {
            return self.refuse("int ** a constant above 16".into());
        }
        let mut acc = Scalar::new(PyTy::Int, Expr::I(1));
        for _ in 0..k {
            acc = self.int_binop(Operator::Mult, acc.e.clone(), a.clone())?;
        }
        Ok(acc)
    }

    /// Python float arithmetic: IEEE, plus ZeroDivisionError for `/ // %` by zero and
    /// CPython's rules for `**`. `oa`/`ob` are the operands before int→float.
    fn float_binop(
        &mut self,
        op: Operator,
        a: &Scalar,
        b: &Scalar,
        oa: &Scalar,
        ob: &Scalar,
    ) -> LowerResult<Scalar> {
        let (x, y) = (Box::new(a.e.clone()), Box::new(b.e.clone()));
        let zero = Expr::Bin(BinOp::FEq, y.clone(), Box::new(Expr::F(0.0)));
        let nonneg = |v: bool, mut s: Scalar| {
            s.nonneg = v;
            s
        };
        match op {
            Operator::Add => {
                let s = self.val(PyTy::Float, Expr::Bin(BinOp::FAdd, x, y))?;
                Ok(nonneg(a.nonneg && b.nonneg, s))
            }
            Operator::Sub => self.val(PyTy::Float, Expr::Bin(BinOp::FSub, x, y)),
            Operator::Mult => {
                let sq = a.e.same(&b.e);
                let s = self.val(PyTy::Float, Expr::Bin(BinOp::FMul, x, y))?;
                Ok(nonneg(sq || (a.nonneg && b.nonneg), s))
            }
            Operator::Div => {
                self.check(zero, ErrKind::ZeroDivision);
                let s = self.val(PyTy::Float, Expr::Bin(BinOp::FDiv, x, y))?;
                Ok(nonneg(a.nonneg && b.nonneg, s))
            }
            Operator::FloorDiv | Operator::Mod => {
                self.check(zero, ErrKind::ZeroDivision);
                let f = if op == Operator::Mod {
                    Fun::PyMod
                } else {
                    Fun::PyFloorDiv
                };
                self.val(PyTy::Float, Expr::Call(f, vec![a.e.clone(), b.e.clone()]))
            }
            Operator::Pow => self.float_pow(a, b, oa, ob),
            _ => self.refuse(format!("float operator {}", op.as_str())),
        }
    }

    fn float_pow(
        &mut self,
        a: &Scalar,
        b: &Scalar,
        _oa: &Scalar,
        ob: &Scalar,
    ) -> LowerResult<Scalar> {
        if b.const_f64() == Some(0.0) {
            return Ok(Scalar::new(PyTy::Float, Expr::F(1.0)));
        }
        let x = || Box::new(a.e.clone());
        let y = || Box::new(b.e.clone());
        let and = |p: Expr, q: Expr| Expr::Bin(BinOp::BAnd, Box::new(p), Box::new(q));
        let finite = |e: Box<Expr>| Expr::Un(UnOp::FIsFinite, e);
        // 0.0 ** negative finite: ZeroDivisionError. CPython's float_pow handles an
        // infinite exponent before the zero base: 0.0 ** -inf is inf.
        self.check(
            and(
                Expr::Bin(BinOp::FEq, x(), Box::new(Expr::F(0.0))),
                and(
                    Expr::Bin(BinOp::FLt, y(), Box::new(Expr::F(0.0))),
                    finite(y()),
                ),
            ),
            ErrKind::ZeroDivision,
        );
        let integral_exp = matches!(ob.ty, PyTy::Int | PyTy::Bool)
            || b.const_f64()
                .is_some_and(|v| v.is_finite() && v.fract() == 0.0);
        let cplx = if integral_exp || a.nonneg {
            None
        } else {
            // negative finite ** finite non-integer: Python returns a complex number.
            let c = and(
                and(
                    Expr::Bin(BinOp::FLt, x(), Box::new(Expr::F(0.0))),
                    finite(x()),
                ),
                and(
                    finite(y()),
                    Expr::Bin(BinOp::FNe, y(), Box::new(Expr::Un(UnOp::FFloor, y()))),
                ),
            );
            let c = self.val(PyTy::Bool, c)?;
            if c.e == Expr::B(false) {
                None
            } else {
                Some(c.e)
            }
        };
        let r = self.val(
            PyTy::Float,
            Expr::Call(Fun::Pow, vec![a.e.clone(), b.e.clone()]),
        )?;
        // Overflow from finite operands is an OverflowError, for a complex result too
        // (complex_pow: "complex exponentiation"): its modulus is |x| ** y, and a
        // real result's magnitude is the same.
        let magnitude = match &cplx {
            None => r.e.clone(),
            Some(_) => {
                let ax = Expr::Un(UnOp::FAbs, x());
                self.val(PyTy::Float, Expr::Call(Fun::Pow, vec![ax, b.e.clone()]))?
                    .e
            }
        };
        let over = and(
            and(Expr::Un(UnOp::FIsInf, Box::new(magnitude)), finite(x())),
            finite(y()),
        );
        self.check(over, ErrKind::Overflow);
        let even = b
            .const_f64()
            .is_some_and(|v| v.is_finite() && v % 2.0 == 0.0);
        Ok(Scalar {
            nonneg: even || a.nonneg,
            cplx,
            ..r
        })
    }

    /// numpy float64 arithmetic: IEEE everywhere, no exceptions (inf/nan and a warning).
    fn np_binop(&mut self, op: Operator, a: &Scalar, b: &Scalar) -> LowerResult<Scalar> {
        let (x, y) = (Box::new(a.e.clone()), Box::new(b.e.clone()));
        let e = match op {
            Operator::Add => Expr::Bin(BinOp::FAdd, x, y),
            Operator::Sub => Expr::Bin(BinOp::FSub, x, y),
            Operator::Mult => Expr::Bin(BinOp::FMul, x, y),
            Operator::Div => Expr::Bin(BinOp::FDiv, x, y),
            Operator::Pow => Expr::Call(Fun::Pow, vec![a.e.clone(), b.e.clone()]),
            _ => return self.refuse(format!("numpy operator {}", op.as_str())),
        };
        let nonneg = match op {
            Operator::Add | Operator::Div => a.nonneg && b.nonneg,
            Operator::Mult => a.e.same(&b.e) || (a.nonneg && b.nonneg),
            Operator::Pow => b.const_f64().is_some_and(|v| v % 2.0 == 0.0),
            _ => false,
        };
        let mut s = self.val(PyTy::NpFloat, e)?;
        s.nonneg = nonneg;
        Ok(s)
    }
}

fn or_flags(a: &Option<Expr>, b: &Option<Expr>) -> Option<Expr> {
    match (a, b) {
        (None, None) => None,
        (Some(x), None) | (None, Some(x)) => Some(x.clone()),
        (Some(x), Some(y)) => Some(Expr::Bin(
            BinOp::BOr,
            Box::new(x.clone()),
            Box::new(y.clone()),
        )),
    }
}

pub(crate) fn as_int(s: &Scalar) -> Expr {
    match s.ty {
        PyTy::Bool => fold(Expr::Un(UnOp::BToI, Box::new(s.e.clone()))),
        _ => s.e.clone(),
    }
}

fn to_np(s: &Scalar) -> Scalar {
    s.clone()
}

/// `and`/`or` with one side known: the checks the lowering writes (e.g. "base is 0
/// and the exponent is negative" with a constant exponent) mostly fold away. Dropping
/// the other side is exact: IR expressions are pure and total.
fn fold_logic(e: Expr) -> Expr {
    let (op, a, b) = match e {
        Expr::Bin(op @ (BinOp::BAnd | BinOp::BOr), a, b) => (op, fold(*a), fold(*b)),
        other => return other,
    };
    let absorbing = op == BinOp::BOr; // `x or True` is True, `x and False` is False
    match (&a, &b) {
        (Expr::B(v), _) | (_, Expr::B(v)) if *v == absorbing => Expr::B(absorbing),
        (Expr::B(_), _) => b,
        (_, Expr::B(_)) => a,
        _ => Expr::Bin(op, Box::new(a), Box::new(b)),
    }
}

/// Evaluates an expression tree with no locals now (with the IR's own evaluator, so
/// folding can never disagree with run time).
pub(crate) fn fold(e: Expr) -> Expr {
    fn is_const(e: &Expr) -> bool {
        match e {
            Expr::F(_) | Expr::I(_) | Expr::B(_) => true,
            Expr::Local(_) => false,
            Expr::Un(_, a) => is_const(a),
            Expr::Bin(_, a, b) => is_const(a) && is_const(b),
            Expr::Call(_, args) => args.iter().all(is_const),
            Expr::Select(c, a, b) => is_const(c) && is_const(a) && is_const(b),
        }
    }
    if matches!(e, Expr::F(_) | Expr::I(_) | Expr::B(_) | Expr::Local(_)) {
        return e;
    }
    if !is_const(&e) {
        return fold_logic(e);
    }
    match stpr_ir::eval::expr(&e, &[]) {
        stpr_ir::Val::F(v) => Expr::F(v),
        stpr_ir::Val::I(v) => Expr::I(v),
        stpr_ir::Val::B(v) => Expr::B(v),
    }
}
