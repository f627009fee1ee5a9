//! Expressions: names, literals, subscripts, truthiness and conditions, `and`/`or`,
//! comparisons (chains included) and unary operators.

use ruff_python_ast::{self as ast, CmpOp};
use stpr_ir::{BinOp, ErrKind, Expr, Fun, Stmt as IStmt, Ty, UnOp};

use super::{as_int, fold, Bind, ExceptionClass, FnLowering};
use crate::value::{PyTy, Scalar, Value};
use crate::{builtins, LowerResult};

impl<'a, 'g> FnLowering<'a, 'g> {
    pub(super) fn lookup_global(&self, name: &str) -> Option<Value<'a>> {
        self.g
            .get(name)
            .cloned()
            .or_else(|| builtins::builtin(name))
    }

    fn name(&mut self, n: &str) -> LowerResult<Value<'a>> {
        if self.local_names.contains(n) {
            // A free name of a lambda, unbound in its function, is a NameError.
            let unbound = if self.free.contains(n) {
                ExceptionClass::Name
            } else {
                ExceptionClass::Unbound
            };
            let maybe_unbound = matches!(self.env.get(n), Some(Bind::Maybe(..)) | None);
            if maybe_unbound && self.comp_split.contains(n) {
                return self.refuse(format!(
                    "{n} may be unbound where a list comprehension reads it (NameError in \
                     Python 3.11, UnboundLocalError from 3.12 on: the tiers would differ)"
                ));
            }
            return match self.env.get(n).cloned() {
                Some(Bind::Val(v)) => Ok(v),
                Some(Bind::Maybe(flag, v)) => {
                    let unset = Expr::Un(UnOp::Not, Box::new(flag));
                    self.check_cls(unset, ErrKind::Explicit, unbound);
                    Ok(v)
                }
                Some(Bind::Unknown) => self.refuse(format!(
                    "{n} may be unbound here (assigned on some paths only, joined at a loop exit)"
                )),
                Some(Bind::Conflict) => {
                    self.refuse(format!("{n} has different types on different paths"))
                }
                // Read before any assignment: UnboundLocalError on this path.
                None => Ok(self.raise_cls(ErrKind::Explicit, unbound)),
            };
        }
        match self.lookup_global(n) {
            Some(v) => Ok(v),
            // NameError on this path (e.g. `math.sqrt` without `import math`).
            None => Ok(self.raise_cls(ErrKind::Explicit, ExceptionClass::Name)),
        }
    }

    pub fn expr(&mut self, e: &'a ast::Expr) -> LowerResult<Value<'a>> {
        match e {
            ast::Expr::NumberLiteral(n) => match &n.value {
                ast::Number::Int(i) => match i.as_i64() {
                    Some(v) => Ok(Value::Scalar(Scalar::new(PyTy::Int, Expr::I(v)))),
                    None => self.refuse("an int literal beyond 64 bits".into()),
                },
                ast::Number::Float(f) => Ok(Value::Scalar(Scalar::new(PyTy::Float, Expr::F(*f)))),
                ast::Number::Complex { .. } => self.refuse("complex literal".into()),
            },
            ast::Expr::BooleanLiteral(b) => {
                Ok(Value::Scalar(Scalar::new(PyTy::Bool, Expr::B(b.value))))
            }
            ast::Expr::NoneLiteral(_) => Ok(Value::None),
            ast::Expr::Name(n) => self.name(n.id.as_str()),
            ast::Expr::Tuple(t) => Ok(Value::Tuple(
                t.elts
                    .iter()
                    .map(|e| self.expr(e))
                    .collect::<LowerResult<_>>()?,
            )),
            ast::Expr::List(t) => Ok(Value::List(
                t.elts
                    .iter()
                    .map(|e| self.expr(e))
                    .collect::<LowerResult<_>>()?,
            )),
            ast::Expr::BinOp(b) => {
                let l = self.expr(&b.left)?;
                let r = self.expr(&b.right)?;
                self.at(e);
                self.binop(b.op, l, r)
            }
            ast::Expr::UnaryOp(u) => {
                if u.op == ast::UnaryOp::Not {
                    let c = self.cond(&u.operand)?;
                    return Ok(Value::Scalar(Scalar::new(
                        PyTy::Bool,
                        fold(Expr::Un(UnOp::Not, Box::new(c))),
                    )));
                }
                let v = self.expr(&u.operand)?;
                self.unary(u.op, v)
            }
            ast::Expr::Compare(c) => {
                let b = self.compare(c)?;
                Ok(Value::Scalar(b))
            }
            ast::Expr::BoolOp(b) => self.boolop_value(b),
            ast::Expr::If(i) => {
                let c = self.cond(&i.test)?;
                // A constant test: the other branch never runs (it may be a recursion).
                if let Expr::B(k) = fold(c.clone()) {
                    return self.expr(if k { &i.body } else { &i.orelse });
                }
                let (mut yo, yv) = self.branch_value(&i.body)?;
                let (mut no, nv) = self.branch_value(&i.orelse)?;
                match self.join(&yv, &mut yo, &nv, &mut no)? {
                    Bind::Val(v) => {
                        self.emit(IStmt::If(c, yo, no));
                        Ok(v)
                    }
                    _ => self.refuse(
                        "a conditional expression whose branches have different types".into(),
                    ),
                }
            }
            ast::Expr::Attribute(a) => {
                let base = self.expr(&a.value)?;
                builtins::attribute(self, base, a.attr.id.as_str())
            }
            ast::Expr::Call(c) => {
                let f = self.expr(&c.func)?;
                self.at(e);
                self.call(f, c)
            }
            ast::Expr::Subscript(s) => {
                let base = self.expr(&s.value)?;
                let idx = self.expr(&s.slice)?;
                self.subscript(base, idx)
            }
            ast::Expr::StringLiteral(s) => Ok(Value::Str(s.value.to_str().to_owned())),
            ast::Expr::Lambda(l) => self.lambda(l),
            ast::Expr::Named(_) => self.refuse("assignment expression (:=)".into()),
            ast::Expr::ListComp(lc) => self.list_comp(lc),
            // Lazy: only its consumer (any/all/min/max/sum/len) knows when it runs.
            ast::Expr::Generator(_) => self.refuse(
                "a generator expression used other than as the argument of \
                 any/all/min/max/sum/len"
                    .into(),
            ),
            ast::Expr::SetComp(_) | ast::Expr::DictComp(_) => {
                self.refuse("set or dict comprehension".into())
            }
            _ => self.refuse("this kind of expression".into()),
        }
    }

    /// Lowers `e` into its own statement list (for a conditional branch).
    fn branch_value(&mut self, e: &'a ast::Expr) -> LowerResult<(Vec<IStmt>, Value<'a>)> {
        let mut v = None;
        let (stmts, _) = self.branch(|fx| {
            v = Some(fx.expr(e)?);
            Ok(())
        })?;
        Ok((stmts, v.unwrap_or(Value::None)))
    }

    fn subscript(&mut self, base: Value<'a>, idx: Value<'a>) -> LowerResult<Value<'a>> {
        if matches!(base, Value::Dead) || matches!(idx, Value::Dead) {
            return Ok(Value::Dead);
        }
        let Value::Scalar(i) = &idx else {
            return self.refuse("a subscript that is not an int".into());
        };
        let Some(k) = i.const_i64() else {
            return self.refuse("a subscript that is not a constant int".into());
        };
        let items: Vec<Value<'a>> = match base {
            Value::Tuple(items) | Value::List(items) => items,
            Value::Array(items) => items.into_iter().map(Value::Scalar).collect(),
            other => return self.refuse(format!("subscript of a {}", other.kind())),
        };
        let n = items.len() as i64;
        let j = if k < 0 { k + n } else { k };
        if j < 0 || j >= n {
            return Ok(self.raise_cls(ErrKind::Value, ExceptionClass::Index));
        }
        Ok(items[j as usize].clone())
    }

    /// Truthiness of a value, as an IR Bool (`if`, `not`, `and`/`or` tests).
    pub fn truth(&mut self, v: &Value<'a>) -> LowerResult<Expr> {
        Ok(match v {
            Value::Scalar(s) => {
                if s.cplx.is_some() {
                    return self.refuse("truth value of a possibly complex number".into());
                }
                match s.ty {
                    PyTy::Bool | PyTy::NpBool => s.e.clone(),
                    PyTy::Int => fold(Expr::Bin(
                        BinOp::INe,
                        Box::new(s.e.clone()),
                        Box::new(Expr::I(0)),
                    )),
                    PyTy::Float | PyTy::NpFloat => fold(Expr::Bin(
                        BinOp::FNe,
                        Box::new(s.e.clone()),
                        Box::new(Expr::F(0.0)),
                    )),
                }
            }
            Value::None | Value::Dead => Expr::B(false),
            Value::Tuple(items) | Value::List(items) => Expr::B(!items.is_empty()),
            Value::Str(t) => Expr::B(!t.is_empty()),
            Value::Array(_) => {
                return self.refuse("truth value of a numpy array (ambiguous in numpy)".into())
            }
            _ => Expr::B(true),
        })
    }

    /// A condition: truthiness, with `and`/`or`/`not` short-circuiting.
    pub fn cond(&mut self, e: &'a ast::Expr) -> LowerResult<Expr> {
        match e {
            ast::Expr::BoolOp(b) => {
                let and = b.op == ast::BoolOp::And;
                let first = self.cond(&b.values[0])?;
                let mut acc = first;
                for v in &b.values[1..] {
                    acc = self.lazy(acc, and, |fx| fx.cond(v))?;
                }
                Ok(acc)
            }
            ast::Expr::UnaryOp(u) if u.op == ast::UnaryOp::Not => {
                let c = self.cond(&u.operand)?;
                Ok(fold(Expr::Un(UnOp::Not, Box::new(c))))
            }
            _ => {
                let v = self.expr(e)?;
                self.truth(&v)
            }
        }
    }

    /// `acc and next()` (or `acc or next()`) over IR Bools, evaluating `next` only when
    /// it decides: its statements (checks that may raise) run under an `if`.
    pub(super) fn lazy(
        &mut self,
        acc: Expr,
        and: bool,
        next: impl FnOnce(&mut Self) -> LowerResult<Expr>,
    ) -> LowerResult<Expr> {
        if let Expr::B(k) = fold(acc.clone()) {
            if k != and {
                return Ok(Expr::B(k));
            }
            return next(self);
        }
        let mut nv = None;
        let (stmts, _) = self.branch(|fx| {
            nv = Some(next(fx)?);
            Ok(())
        })?;
        let nv = nv.unwrap_or(Expr::B(false));
        if stmts.is_empty() {
            let op = if and { BinOp::BAnd } else { BinOp::BOr };
            return Ok(fold(Expr::Bin(op, Box::new(acc), Box::new(nv))));
        }
        let t = self.slot(Ty::Bool)?;
        self.emit(IStmt::Set(t, acc));
        let mut body = stmts;
        body.push(IStmt::Set(t, nv));
        let test = if and {
            Expr::Local(t)
        } else {
            Expr::Un(UnOp::Not, Box::new(Expr::Local(t)))
        };
        self.emit(IStmt::If(test, body, vec![]));
        Ok(Expr::Local(t))
    }

    /// `a and b` / `a or b` as a value: the result is one of the operands, so both must
    /// have the same type (except in `return` and conditions, handled elsewhere).
    fn boolop_value(&mut self, b: &'a ast::ExprBoolOp) -> LowerResult<Value<'a>> {
        let and = b.op == ast::BoolOp::And;
        let mut acc = self.expr(&b.values[0])?;
        for v in &b.values[1..] {
            let Value::Scalar(a) = acc.clone() else {
                return self.refuse("and/or over non-numbers".into());
            };
            let t = self.truth(&acc)?;
            let (mut stmts, nv) = self.branch_value(v)?;
            let Value::Scalar(n) = nv else {
                return self.refuse("and/or over non-numbers".into());
            };
            if n.ty != a.ty || n.cplx.is_some() {
                return self.refuse(format!(
                    "`{}` of a {} and a {} as a value",
                    if and { "and" } else { "or" },
                    a.ty.name(),
                    n.ty.name()
                ));
            }
            let slot = self.slot(a.ty.ir())?;
            self.emit(IStmt::Set(slot, a.e.clone()));
            stmts.push(IStmt::Set(slot, n.e.clone()));
            let test = if and {
                t
            } else {
                Expr::Un(UnOp::Not, Box::new(t))
            };
            self.emit(IStmt::If(fold(test), stmts, vec![]));
            acc = Value::Scalar(Scalar {
                nonneg: a.nonneg && n.nonneg,
                ..Scalar::new(a.ty, Expr::Local(slot))
            });
        }
        Ok(acc)
    }

    fn compare(&mut self, c: &'a ast::ExprCompare) -> LowerResult<Scalar> {
        let mut left = self.expr(&c.left)?;
        let mut acc: Option<Expr> = None;
        let mut ty = PyTy::Bool;
        for (op, right_e) in c.ops.iter().zip(c.comparators.iter()) {
            let l = left.clone();
            let step = |fx: &mut Self| -> LowerResult<(Expr, Value<'a>, PyTy)> {
                let r = fx.expr(right_e)?;
                let (b, t) = fx.cmp(*op, &l, &r)?;
                Ok((b, r, t))
            };
            match acc {
                None => {
                    let (b, r, t) = step(self)?;
                    acc = Some(b);
                    left = r;
                    ty = t;
                }
                Some(a) => {
                    // Chains: `a < b < c` is `a < b and b < c`, with c only evaluated
                    // when a < b. The value is the first false comparison's or the last.
                    let mut out = None;
                    let e = self.lazy(a, true, |fx| {
                        let (b, r, t) = step(fx)?;
                        out = Some((r, t));
                        Ok(b)
                    })?;
                    let (r, t) = out.unwrap_or((Value::None, PyTy::Bool));
                    if t != ty {
                        return self
                            .refuse("a comparison chain mixing numpy and Python values".into());
                    }
                    left = r;
                    acc = Some(e);
                }
            }
        }
        let e = acc.unwrap_or(Expr::B(true));
        self.val(ty, e)
    }

    /// One comparison; returns the Bool and its Python type (bool or numpy.bool_).
    pub fn cmp(&mut self, op: CmpOp, l: &Value<'a>, r: &Value<'a>) -> LowerResult<(Expr, PyTy)> {
        match op {
            CmpOp::Is | CmpOp::IsNot => {
                let same = match (l, r) {
                    (Value::None, Value::None) => true,
                    (Value::None, Value::Scalar(_)) | (Value::Scalar(_), Value::None) => false,
                    _ => return self.refuse("`is` between values other than None".into()),
                };
                return Ok((Expr::B(same == (op == CmpOp::Is)), PyTy::Bool));
            }
            CmpOp::In | CmpOp::NotIn if matches!(r, Value::Str(_)) => {
                return self.str_cmp(op, l, r);
            }
            CmpOp::In | CmpOp::NotIn => {
                let (Value::Tuple(items) | Value::List(items)) = r else {
                    return self.refuse("`in` over something other than a literal tuple".into());
                };
                let mut acc = Expr::B(false);
                let mut ty = PyTy::Bool;
                for it in items {
                    // `in` tests identity before `==`: a NaN is in a tuple holding that
                    // same object (`math.nan in (math.nan,)`, `d in (d,)`), which `==`
                    // alone cannot see and the lowering does not track.
                    if may_be_nan(l) && may_be_nan(it) {
                        return self.refuse(
                            "`in` where the value and an item may both be NaN (Python \
                             compares identity first, so the same NaN object is found)"
                                .into(),
                        );
                    }
                    let (b, t) = self.cmp(CmpOp::Eq, l, it)?;
                    if t != PyTy::Bool {
                        ty = t;
                    }
                    acc = fold(Expr::Bin(BinOp::BOr, Box::new(acc), Box::new(b)));
                }
                if ty != PyTy::Bool {
                    return self.refuse("`in` with numpy values".into());
                }
                if op == CmpOp::NotIn {
                    acc = fold(Expr::Un(UnOp::Not, Box::new(acc)));
                }
                return Ok((acc, PyTy::Bool));
            }
            _ => {}
        }
        if matches!(l, Value::Dead) || matches!(r, Value::Dead) {
            return Ok((Expr::B(false), PyTy::Bool));
        }
        let eq = matches!(op, CmpOp::Eq | CmpOp::NotEq);
        if matches!(l, Value::Str(_)) || matches!(r, Value::Str(_)) {
            return self.str_cmp(op, l, r);
        }
        let (a, b) = match (l, r) {
            (Value::Scalar(a), Value::Scalar(b)) => (a, b),
            (Value::None, _) | (_, Value::None) if eq => {
                let same = matches!((l, r), (Value::None, Value::None));
                return Ok((Expr::B(same == (op == CmpOp::Eq)), PyTy::Bool));
            }
            (Value::None, _) | (_, Value::None) => {
                return Ok((self.raise_bool(ErrKind::Type), PyTy::Bool))
            }
            // A list never equals a tuple; ordering them is a TypeError.
            (Value::Tuple(_), Value::List(_)) | (Value::List(_), Value::Tuple(_)) if eq => {
                return Ok((Expr::B(op == CmpOp::NotEq), PyTy::Bool));
            }
            (Value::Tuple(_), Value::List(_)) | (Value::List(_), Value::Tuple(_)) => {
                return Ok((self.raise_bool(ErrKind::Type), PyTy::Bool))
            }
            _ => return self.refuse(format!("comparison of a {} with a {}", l.kind(), r.kind())),
        };
        for s in [a, b] {
            if let Some(c) = &s.cplx {
                if eq {
                    return self.refuse("== on a possibly complex number".into());
                }
                self.check(c.clone(), ErrKind::Type);
            }
        }
        let np = a.ty == PyTy::NpFloat
            || b.ty == PyTy::NpFloat
            || a.ty == PyTy::NpBool
            || b.ty == PyTy::NpBool;
        let rty = if np { PyTy::NpBool } else { PyTy::Bool };
        if a.ty == PyTy::NpBool || b.ty == PyTy::NpBool {
            return self.refuse("comparison of numpy bools".into());
        }
        let (fop, iop) = match op {
            CmpOp::Eq => (BinOp::FEq, BinOp::IEq),
            CmpOp::NotEq => (BinOp::FNe, BinOp::INe),
            CmpOp::Lt => (BinOp::FLt, BinOp::ILt),
            CmpOp::LtE => (BinOp::FLe, BinOp::ILe),
            CmpOp::Gt => (BinOp::FGt, BinOp::IGt),
            _ => (BinOp::FGe, BinOp::IGe),
        };
        let int_like = |s: &Scalar| matches!(s.ty, PyTy::Int | PyTy::Bool);
        let e = if int_like(a) && int_like(b) {
            Expr::Bin(iop, Box::new(as_int(a)), Box::new(as_int(b)))
        } else if a.ty.is_float() && b.ty.is_float() {
            Expr::Bin(fop, Box::new(a.e.clone()), Box::new(b.e.clone()))
        } else {
            // int vs float: exact, as Python compares them (not via float(int)).
            let (i, f, flip) = if int_like(a) {
                (a, b, false)
            } else {
                (b, a, true)
            };
            if let Some(k) = i.const_i64() {
                // Exactly a float (`k as f64` rounds 2**53 + 1 down to 2**53).
                if k.unsigned_abs() <= 1 << 53 {
                    let kf = Expr::F(k as f64);
                    let (x, y) = if flip {
                        (f.e.clone(), kf)
                    } else {
                        (kf, f.e.clone())
                    };
                    return Ok((fold(Expr::Bin(fop, Box::new(x), Box::new(y))), rty));
                }
            }
            let c = self.val(
                PyTy::Int,
                Expr::Call(Fun::ICmpF, vec![as_int(i), f.e.clone()]),
            )?;
            // c is -1/0/1 for int <=> float, 2 when unordered; flip for float <=> int.
            let c = c.e;
            let is = |v: i64| Expr::Bin(BinOp::IEq, Box::new(c.clone()), Box::new(Expr::I(v)));
            let or = |x: Expr, y: Expr| Expr::Bin(BinOp::BOr, Box::new(x), Box::new(y));
            let (lt, gt) = if flip {
                (is(1), is(-1))
            } else {
                (is(-1), is(1))
            };
            match op {
                CmpOp::Eq => is(0),
                CmpOp::NotEq => Expr::Un(UnOp::Not, Box::new(is(0))),
                CmpOp::Lt => lt,
                CmpOp::LtE => or(lt, is(0)),
                CmpOp::Gt => gt,
                _ => or(gt, is(0)),
            }
        };
        Ok((fold(e), rty))
    }

    fn raise_bool(&mut self, k: ErrKind) -> Expr {
        self.raise_now(k);
        Expr::B(false)
    }

    fn unary(&mut self, op: ast::UnaryOp, v: Value<'a>) -> LowerResult<Value<'a>> {
        if let Value::Dead = v {
            return Ok(Value::Dead);
        }
        let Value::Scalar(s) = v else {
            if let Value::Array(items) = v {
                if op == ast::UnaryOp::USub {
                    let mut out = Vec::new();
                    for s in items {
                        out.push(self.val(s.ty, Expr::Un(UnOp::FNeg, Box::new(s.e)))?);
                    }
                    return Ok(Value::Array(out));
                }
            }
            return Ok(self.raise_now(ErrKind::Type));
        };
        match op {
            ast::UnaryOp::UAdd if s.ty.is_float() || s.ty == PyTy::Int => Ok(Value::Scalar(s)),
            ast::UnaryOp::UAdd | ast::UnaryOp::USub if matches!(s.ty, PyTy::Int | PyTy::Bool) => {
                let i = as_int(&s);
                if op == ast::UnaryOp::UAdd {
                    return Ok(Value::Scalar(self.val(PyTy::Int, i)?));
                }
                self.check(
                    Expr::Bin(BinOp::IEq, Box::new(i.clone()), Box::new(Expr::I(i64::MIN))),
                    ErrKind::IntOverflow,
                );
                Ok(Value::Scalar(
                    self.val(PyTy::Int, Expr::Un(UnOp::INeg, Box::new(i)))?,
                ))
            }
            ast::UnaryOp::USub if s.ty.is_float() => {
                let mut r = self.val(s.ty, Expr::Un(UnOp::FNeg, Box::new(s.e)))?;
                r.cplx = s.cplx;
                Ok(Value::Scalar(r))
            }
            _ => self.refuse(format!("unary {} on a {}", op.as_str(), s.ty.name())),
        }
    }
}

/// Could this value be a NaN float object (anything but a non-NaN float constant)?
fn may_be_nan(v: &Value) -> bool {
    match v {
        Value::Scalar(s) => s.ty.is_float() && !matches!(s.e, Expr::F(f) if !f.is_nan()),
        _ => false,
    }
}
