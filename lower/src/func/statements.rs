//! Statements: assignments, `if` chains and the joins of their paths, `return` (from
//! the predicate, the bounding-box function or an inlined helper), `raise`, `assert`.

use std::collections::HashMap;

use ruff_python_ast::{self as ast, Stmt};
use stpr_ir::{ErrKind, Expr, Ret, Stmt as IStmt, UnOp};

use super::{fold, Bind, ExceptionClass, FnLowering};
use crate::value::{PyTy, Scalar, Value};
use crate::{builtins, LowerResult};

impl<'a, 'g> FnLowering<'a, 'g> {
    pub(super) fn body(&mut self, stmts: &'a [Stmt]) -> LowerResult<()> {
        for s in stmts {
            if self.done {
                break;
            }
            self.deferred()?;
            if self.stmts_emitted > self.opts.max_stmts {
                return self.refuse(format!(
                    "more than {} IR statements after inlining and unrolling",
                    self.opts.max_stmts
                ));
            }
            self.stmt(s)?;
        }
        Ok(())
    }

    pub(super) fn stmt(&mut self, s: &'a Stmt) -> LowerResult<()> {
        self.at(s);
        match s {
            Stmt::Return(r) => self.ret(r.value.as_deref()),
            Stmt::Assign(a) => {
                let v = self.expr(&a.value)?;
                for t in &a.targets {
                    self.assign(t, v.clone())?;
                }
                Ok(())
            }
            Stmt::AnnAssign(a) => match &a.value {
                Some(v) => {
                    let v = self.expr(v)?;
                    self.assign(&a.target, v)
                }
                None => Ok(()),
            },
            Stmt::AugAssign(a) => {
                let ast::Expr::Name(_) = &*a.target else {
                    return self
                        .refuse("augmented assignment to something other than a name".into());
                };
                let cur = self.expr(&a.target)?;
                if matches!(cur, Value::List(_)) {
                    // list += extends the list in place (any alias sees it).
                    return self.refuse(
                        "augmented assignment to a list (it mutates the list in place)".into(),
                    );
                }
                let rhs = self.expr(&a.value)?;
                let v = self.binop(a.op, cur, rhs)?;
                self.assign(&a.target, v)
            }
            Stmt::If(i) => self.if_chain(&i.test, &i.body, &i.elif_else_clauses),
            Stmt::For(f) => self.for_loop(f),
            Stmt::Expr(e) => {
                if matches!(
                    *e.value,
                    ast::Expr::StringLiteral(_) | ast::Expr::NumberLiteral(_)
                ) {
                    return Ok(());
                }
                self.expr(&e.value).map(|_| ())
            }
            Stmt::Pass(_) => Ok(()),
            Stmt::Raise(r) => {
                let cls = self.raised_class(r);
                // The exception's arguments (and the cause) are evaluated first: an
                // exception of theirs is what propagates.
                if cls != ExceptionClass::Unknown {
                    if let Some(ast::Expr::Call(c)) = r.exc.as_deref() {
                        let args = c.arguments.args.iter();
                        let kws = c.arguments.keywords.iter().map(|k| &k.value);
                        self.exc_args(args.chain(kws).chain(r.cause.as_deref()))?;
                    } else {
                        self.exc_args(r.cause.as_deref())?;
                    }
                }
                let then = self.raise_stmts(ErrKind::Explicit, cls);
                self.out.extend(then);
                self.done = true;
                Ok(())
            }
            Stmt::Assert(a) => {
                let c = self.cond(&a.test)?;
                let fails = fold(Expr::Un(UnOp::Not, Box::new(c)));
                match a.msg.as_deref() {
                    Some(m) if fails != Expr::B(false) && !self.tries.is_empty() => {
                        // The message is evaluated only when the test fails; an
                        // exception of its own replaces the AssertionError.
                        let (mut then, _) = self.branch(|fx| fx.exc_args(Some(m)))?;
                        then.extend(self.raise_stmts(ErrKind::Explicit, ExceptionClass::Assertion));
                        self.emit(IStmt::If(fails, then, vec![]));
                    }
                    _ => self.check_cls(fails, ErrKind::Explicit, ExceptionClass::Assertion),
                }
                Ok(())
            }
            Stmt::Import(_) | Stmt::ImportFrom(_) => {
                for (name, v) in builtins::import(s, self.opts, self.line)? {
                    self.env.insert(name, Bind::Val(v));
                }
                Ok(())
            }
            Stmt::Break(_) | Stmt::Continue(_) => {
                let brk = matches!(s, Stmt::Break(_));
                let Some(cx) = self.loops.last() else {
                    return self.refuse("break/continue outside a loop".into());
                };
                let target = if brk { cx.brk_depth } else { cx.cont_depth };
                self.land(brk)?;
                self.emit(IStmt::Exit((self.blocks - target - 1) as u32));
                self.done = true;
                Ok(())
            }
            Stmt::While(w) => self.while_loop(w),
            Stmt::FunctionDef(_) => self.refuse("a function defined inside a function".into()),
            Stmt::Try(t) => self.try_stmt(t),
            Stmt::With(_) => self.refuse("with statement".into()),
            Stmt::Global(_) | Stmt::Nonlocal(_) => self.refuse("global/nonlocal".into()),
            Stmt::ClassDef(_) => self.refuse("class definition".into()),
            _ => self.refuse("this kind of statement".into()),
        }
    }

    /// Evaluates what an exception is built from (a raised class's arguments, an
    /// assert's message) for the exceptions it raises itself. Outside any `try` every
    /// exception is the same Raised verdict, so it is not lowered there.
    fn exc_args(&mut self, args: impl IntoIterator<Item = &'a ast::Expr>) -> LowerResult<()> {
        if self.tries.is_empty() {
            return Ok(());
        }
        for a in args {
            let ast::Expr::FString(f) = a else {
                self.expr(a)?;
                continue;
            };
            // str() and repr() of the subset's values never raise; a format spec can.
            for part in f.value.as_slice() {
                let ast::FStringPart::FString(fs) = part else {
                    continue;
                };
                for i in fs.elements.interpolations() {
                    let v = self.expr(&i.expression)?;
                    if let Some(spec) = &i.format_spec {
                        if spec.elements.interpolations().next().is_some()
                            || !plain_format_spec(
                                &v,
                                &spec
                                    .elements
                                    .literals()
                                    .map(|l| &*l.value)
                                    .collect::<String>(),
                            )
                        {
                            return self.refuse(
                                "a format spec in an exception message inside try/except".into(),
                            );
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn ret(&mut self, value: Option<&'a ast::Expr>) -> LowerResult<()> {
        if let Some(i) = self.inline.last() {
            if i.block_depth != usize::MAX {
                return self.helper_return(value);
            }
            return self.bbox_return(value);
        }
        match value {
            None => {
                self.emit(IStmt::Return(Ret::NotBool));
                self.done = true;
                Ok(())
            }
            Some(e) => self.return_expr(e),
        }
    }

    /// `return e` in the predicate: Python value semantics of `and`/`or`/`x if c else y`
    /// are kept per path, so `return d < r and z` is a verdict on one path and NotBool
    /// on the other.
    fn return_expr(&mut self, e: &'a ast::Expr) -> LowerResult<()> {
        match e {
            ast::Expr::BoolOp(b) => {
                let (first, rest) = b.values.split_first().expect("parser gives two or more");
                let v = self.expr(first)?;
                let t = self.truth(&v)?;
                let rest_expr = rest_boolop(b, rest);
                let (yes, yes_done) = self.branch(|fx| {
                    if b.op == ast::BoolOp::And {
                        fx.return_rest(&rest_expr)
                    } else {
                        fx.return_value(&v)
                    }
                })?;
                let (no, no_done) = self.branch(|fx| {
                    if b.op == ast::BoolOp::And {
                        fx.return_value(&v)
                    } else {
                        fx.return_rest(&rest_expr)
                    }
                })?;
                self.emit(IStmt::If(t, yes, no));
                self.done = yes_done && no_done;
                Ok(())
            }
            ast::Expr::If(i) => {
                let c = self.cond(&i.test)?;
                let (yes, a) = self.branch(|fx| fx.return_expr(&i.body))?;
                let (no, b) = self.branch(|fx| fx.return_expr(&i.orelse))?;
                self.emit(IStmt::If(c, yes, no));
                self.done = a && b;
                Ok(())
            }
            _ => {
                let v = self.expr(e)?;
                self.return_value(&v)
            }
        }
    }

    fn return_rest(&mut self, rest: &RestBoolOp<'a>) -> LowerResult<()> {
        match rest {
            RestBoolOp::One(e) => self.return_expr(e),
            RestBoolOp::Many(op, items) => {
                let (first, more) = items.split_first().expect("two or more");
                let v = self.expr(first)?;
                let t = self.truth(&v)?;
                let more = if more.len() == 1 {
                    RestBoolOp::One(more[0])
                } else {
                    RestBoolOp::Many(*op, more.to_vec())
                };
                let and = *op == ast::BoolOp::And;
                let (yes, a) = self.branch(|fx| {
                    if and {
                        fx.return_rest(&more)
                    } else {
                        fx.return_value(&v)
                    }
                })?;
                let (no, b) = self.branch(|fx| {
                    if and {
                        fx.return_value(&v)
                    } else {
                        fx.return_rest(&more)
                    }
                })?;
                self.emit(IStmt::If(t, yes, no));
                self.done = a && b;
                Ok(())
            }
        }
    }

    fn return_value(&mut self, v: &Value<'a>) -> LowerResult<()> {
        let r = match v {
            Value::Scalar(s) if s.ty == PyTy::Bool => Ret::Value(vec![s.e.clone()]),
            _ => Ret::NotBool,
        };
        self.emit(IStmt::Return(r));
        self.done = true;
        Ok(())
    }

    fn bbox_return(&mut self, value: Option<&'a ast::Expr>) -> LowerResult<()> {
        let v = match value {
            Some(e) => self.expr(e)?,
            None => Value::None,
        };
        let items = match v {
            Value::Tuple(items) | Value::List(items) if items.len() == 6 => items,
            _ => {
                self.emit(IStmt::Return(Ret::Raise(ErrKind::BadBox)));
                self.done = true;
                return Ok(());
            }
        };
        let mut out = Vec::new();
        for it in items {
            match it {
                Value::Scalar(s) if s.cplx.is_none() && s.ty == PyTy::Int => {
                    out.push(Expr::Un(UnOp::IToF, Box::new(s.e)))
                }
                Value::Scalar(s) if s.cplx.is_none() && s.ty.is_float() => out.push(s.e),
                _ => {
                    self.emit(IStmt::Return(Ret::Raise(ErrKind::BadBox)));
                    self.done = true;
                    return Ok(());
                }
            }
        }
        self.emit(IStmt::Return(Ret::Value(out)));
        self.done = true;
        Ok(())
    }

    /// `return v` inside an inlined helper: the value goes to the call's result slots
    /// and control leaves the helper's block.
    pub(super) fn helper_return(&mut self, value: Option<&'a ast::Expr>) -> LowerResult<()> {
        let v = match value {
            Some(e) => self.expr(e)?,
            None => Value::None,
        };
        let idx = self.inline.len() - 1;
        let shape = self.inline[idx].result.take();
        let merged = match shape {
            None => {
                let s = self.fresh_like(&v)?;
                self.store_into(&s, &v)?;
                s
            }
            Some(s) => {
                if !self.store_into(&s, &v)? {
                    let name = self.inline[idx].name.clone();
                    return self.refuse(format!("helper {name} returns values of different types"));
                }
                s
            }
        };
        self.inline[idx].result = Some(merged);
        let depth = self.blocks - self.inline[idx].block_depth - 1;
        self.emit(IStmt::Exit(depth as u32));
        self.done = true;
        Ok(())
    }

    /// Slots shaped like `v` (scalars become locals, constants of None/modules stay).
    pub(super) fn fresh_like(&mut self, v: &Value<'a>) -> LowerResult<Value<'static>> {
        Ok(match v {
            Value::Scalar(s) => {
                if s.cplx.is_some() {
                    return self.refuse("a possibly complex value flows out of a helper".into());
                }
                let slot = self.slot(s.ty.ir())?;
                Value::Scalar(Scalar {
                    nonneg: s.nonneg,
                    ..Scalar::new(s.ty, Expr::Local(slot))
                })
            }
            Value::Tuple(items) => Value::Tuple(
                items
                    .iter()
                    .map(|i| self.fresh_like(i))
                    .collect::<LowerResult<_>>()?,
            ),
            Value::List(items) => Value::List(
                items
                    .iter()
                    .map(|i| self.fresh_like(i))
                    .collect::<LowerResult<_>>()?,
            ),
            Value::Array(items) => {
                let mut out = Vec::new();
                for s in items {
                    let slot = self.slot(s.ty.ir())?;
                    out.push(Scalar::new(s.ty, Expr::Local(slot)));
                }
                Value::Array(out)
            }
            Value::None => Value::None,
            _ => return self.refuse(format!("a helper returns a {}", v.kind())),
        })
    }

    /// Emits `dst = v` slot by slot; false when the shapes or types differ.
    pub(super) fn store_into(&mut self, dst: &Value<'_>, v: &Value<'a>) -> LowerResult<bool> {
        match (dst, v) {
            (Value::Scalar(d), Value::Scalar(s)) if d.ty == s.ty && s.cplx.is_none() => {
                if let Expr::Local(slot) = d.e {
                    self.emit(IStmt::Set(slot, s.e.clone()));
                }
                Ok(true)
            }
            (Value::Tuple(d), Value::Tuple(s)) | (Value::List(d), Value::List(s))
                if d.len() == s.len() =>
            {
                for (a, b) in d.iter().zip(s) {
                    if !self.store_into(a, b)? {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            (Value::Array(d), Value::Array(s)) if d.len() == s.len() => {
                for (a, b) in d.iter().zip(s) {
                    if !self.store_into(&Value::Scalar(a.clone()), &Value::Scalar(b.clone()))? {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            (Value::None, Value::None) => Ok(true),
            _ => Ok(false),
        }
    }

    pub(super) fn assign(&mut self, target: &'a ast::Expr, v: Value<'a>) -> LowerResult<()> {
        match target {
            ast::Expr::Name(n) => {
                self.env.insert(n.id.as_str().to_owned(), Bind::Val(v));
                Ok(())
            }
            ast::Expr::Tuple(ast::ExprTuple { elts, .. })
            | ast::Expr::List(ast::ExprList { elts, .. }) => {
                if elts.iter().any(|e| matches!(e, ast::Expr::Starred(_))) {
                    return self.refuse("starred assignment".into());
                }
                let items = match v {
                    Value::Tuple(items) | Value::List(items) => items,
                    Value::Array(items) => items.into_iter().map(Value::Scalar).collect(),
                    _ => {
                        // Unpacking a number: TypeError on every path through here.
                        self.raise_now(ErrKind::Type);
                        self.done = true;
                        return Ok(());
                    }
                };
                if items.len() != elts.len() {
                    self.raise_now(ErrKind::Value);
                    self.done = true;
                    return Ok(());
                }
                for (t, v) in elts.iter().zip(items) {
                    self.assign(t, v)?;
                }
                Ok(())
            }
            _ => self.refuse("assignment to an attribute or item".into()),
        }
    }

    fn if_chain(
        &mut self,
        test: &'a ast::Expr,
        body: &'a [Stmt],
        rest: &'a [ast::ElifElseClause],
    ) -> LowerResult<()> {
        let c = self.cond(test)?;
        if let Expr::B(k) = fold(c.clone()) {
            // A constant condition (`if not animal_present:`): only one branch exists.
            return if k {
                self.body(body)
            } else {
                match rest.split_first() {
                    None => Ok(()),
                    Some((first, more)) => match &first.test {
                        Some(t) => self.if_chain(t, &first.body, more),
                        None => self.body(&first.body),
                    },
                }
            };
        }
        let env0 = self.env.clone();
        let (yes, yes_done) = self.branch(|fx| fx.body(body))?;
        let env_yes = std::mem::replace(&mut self.env, env0);
        let (mut no, no_done) = self.branch(|fx| match rest.split_first() {
            None => Ok(()),
            Some((first, more)) => match &first.test {
                Some(t) => fx.if_chain(t, &first.body, more),
                None => fx.body(&first.body),
            },
        })?;
        let env_no = std::mem::take(&mut self.env);
        let mut yes = yes;
        self.env = self.merge(env_yes, yes_done, &mut yes, env_no, no_done, &mut no)?;
        self.emit(IStmt::If(c, yes, no));
        self.done = yes_done && no_done;
        Ok(())
    }

    /// Joins the names of two paths; a name whose value differs gets a slot set at the
    /// end of each path. Paths that returned do not take part.
    fn merge(
        &mut self,
        a: HashMap<String, Bind<'a>>,
        a_done: bool,
        a_out: &mut Vec<IStmt>,
        b: HashMap<String, Bind<'a>>,
        b_done: bool,
        b_out: &mut Vec<IStmt>,
    ) -> LowerResult<HashMap<String, Bind<'a>>> {
        if a_done {
            return Ok(b);
        }
        if b_done {
            return Ok(a);
        }
        let mut names: Vec<&String> = a.keys().chain(b.keys()).collect();
        names.sort();
        names.dedup();
        let mut out = HashMap::new();
        for n in names {
            let m = match (a.get(n), b.get(n)) {
                (Some(Bind::Val(x)), Some(Bind::Val(y))) => self.join(x, a_out, y, b_out)?,
                (Some(Bind::Conflict), _) | (_, Some(Bind::Conflict)) => Bind::Conflict,
                (Some(Bind::Unknown), _) | (_, Some(Bind::Unknown)) => Bind::Unknown,
                (x, y) => self.join_maybe(x, a_out, y, b_out)?,
            };
            out.insert(n.clone(), m);
        }
        Ok(out)
    }

    pub(super) fn join(
        &mut self,
        x: &Value<'a>,
        xo: &mut Vec<IStmt>,
        y: &Value<'a>,
        yo: &mut Vec<IStmt>,
    ) -> LowerResult<Bind<'a>> {
        Ok(match (x, y) {
            // A path whose value always raised never gets here at run time.
            (Value::Dead, v) | (v, Value::Dead) => Bind::Val(v.clone()),
            (Value::Scalar(p), Value::Scalar(q))
                if p.ty == q.ty && p.cplx.is_none() && q.cplx.is_none() =>
            {
                // `same`: the derived `==` says `0.0 == -0.0`, and their signs show.
                if p.e.same(&q.e) {
                    Bind::Val(x.clone())
                } else {
                    let s = self.slot(p.ty.ir())?;
                    xo.push(IStmt::Set(s, p.e.clone()));
                    yo.push(IStmt::Set(s, q.e.clone()));
                    Bind::Val(Value::Scalar(Scalar {
                        nonneg: p.nonneg && q.nonneg,
                        ..Scalar::new(p.ty, Expr::Local(s))
                    }))
                }
            }
            (Value::Tuple(p), Value::Tuple(q)) | (Value::List(p), Value::List(q))
                if p.len() == q.len() =>
            {
                let mut items = Vec::new();
                for (a, b) in p.iter().zip(q) {
                    match self.join(a, xo, b, yo)? {
                        Bind::Val(v) => items.push(v),
                        other => return Ok(other),
                    }
                }
                Bind::Val(if matches!(x, Value::List(_)) {
                    Value::List(items)
                } else {
                    Value::Tuple(items)
                })
            }
            (Value::None, Value::None) => Bind::Val(Value::None),
            (Value::Module(p), Value::Module(q)) if p == q => Bind::Val(x.clone()),
            (Value::Builtin(p), Value::Builtin(q)) if p == q => Bind::Val(x.clone()),
            (Value::User(p), Value::User(q)) if std::ptr::eq(*p, *q) => Bind::Val(x.clone()),
            (Value::Str(p), Value::Str(q)) if p == q => Bind::Val(x.clone()),
            (Value::Lambda(p), Value::Lambda(q)) if std::rc::Rc::ptr_eq(p, q) => {
                Bind::Val(x.clone())
            }
            _ => Bind::Conflict,
        })
    }
}

/// A format spec that `format(v, spec)` accepts for a Python number (it cannot
/// raise): `[width][.precision][eEfFgG%]`, precision only with a float or a type code.
fn plain_format_spec(v: &Value, spec: &str) -> bool {
    let Value::Scalar(s) = v else {
        return false;
    };
    if s.cplx.is_some() || !matches!(s.ty, PyTy::Float | PyTy::Int | PyTy::Bool) {
        return false;
    }
    let (body, code) = match spec.char_indices().last() {
        Some((i, c)) if "eEfFgG%".contains(c) => (&spec[..i], Some(c)),
        _ => (spec, None),
    };
    let (width, prec) = match body.split_once('.') {
        Some((w, p)) => (w, Some(p)),
        None => (body, None),
    };
    let digits = |t: &str, max: usize| t.len() <= max && t.bytes().all(|b| b.is_ascii_digit());
    let prec_ok = match prec {
        None => true,
        Some(p) => !p.is_empty() && digits(p, 2) && (code.is_some() || s.ty == PyTy::Float),
    };
    digits(width, 3) && prec_ok
}

enum RestBoolOp<'a> {
    One(&'a ast::Expr),
    Many(ast::BoolOp, Vec<&'a ast::Expr>),
}

fn rest_boolop<'a>(b: &'a ast::ExprBoolOp, rest: &'a [ast::Expr]) -> RestBoolOp<'a> {
    if rest.len() == 1 {
        RestBoolOp::One(&rest[0])
    } else {
        RestBoolOp::Many(b.op, rest.iter().collect())
    }
}
