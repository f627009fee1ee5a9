//! Control flow beyond `if`/`for`: `try`/`except` (a raise the handler catches jumps
//! to it), `while` loops with a condition known at every iteration, lambdas, names
//! bound on some paths only, and string constants compared at compile time.

use std::collections::{HashMap, HashSet};
use std::rc::Rc;

use ruff_python_ast::{self as ast, CmpOp, Stmt};
use stpr_ir::{ErrKind, Expr, Ret, Stmt as IStmt, Ty};

use super::{collect_assigned, fold, Bind, FnLowering, Inline, Landing, MAX_INLINE_DEPTH};
use crate::value::{Lambda, PyTy, Value};
use crate::LowerResult;

/// The Python class of a raise, as far as handlers can tell. [`ErrKind`] is for
/// messages: `Value` is also an IndexError, `Explicit` a NameError or anything raised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ExceptionClass {
    ZeroDivision,
    Value,
    Overflow,
    Type,
    Index,
    Name,
    Unbound,
    Assertion,
    /// A `raise` of something the lowering cannot classify.
    Unknown,
    /// Not a Python exception: an int that left 64 bits (the interpreter takes the
    /// point) or a bad bounding box.
    Never,
}

impl ExceptionClass {
    pub fn of(k: ErrKind) -> ExceptionClass {
        match k {
            ErrKind::ZeroDivision => ExceptionClass::ZeroDivision,
            ErrKind::MathDomain | ErrKind::Value => ExceptionClass::Value,
            ErrKind::Overflow => ExceptionClass::Overflow,
            ErrKind::Type => ExceptionClass::Type,
            ErrKind::Explicit => ExceptionClass::Unknown,
            ErrKind::IntOverflow | ErrKind::BadBox => ExceptionClass::Never,
        }
    }

    /// Whether `except <name>` catches it (the builtin class of that name).
    fn is_a(self, name: &str) -> bool {
        use ExceptionClass::*;
        match name {
            "Exception" => !matches!(self, Never | Unknown),
            "ArithmeticError" => matches!(self, ZeroDivision | Overflow),
            "ZeroDivisionError" => self == ZeroDivision,
            "OverflowError" => self == Overflow,
            "ValueError" => self == Value,
            "TypeError" => self == Type,
            "IndexError" | "LookupError" => self == Index,
            "NameError" => matches!(self, Name | Unbound),
            "UnboundLocalError" => self == Unbound,
            "AssertionError" => self == Assertion,
            _ => false,
        }
    }
}

/// Builtin exception classes a handler may name. The ones past `AssertionError` are
/// never raised by the compiled subset (RecursionError and MemoryError included: the
/// compiled tier has no run-time recursion or allocation).
const HANDLER_NAMES: [&str; 21] = [
    "Exception",
    "ArithmeticError",
    "ZeroDivisionError",
    "OverflowError",
    "ValueError",
    "TypeError",
    "IndexError",
    "LookupError",
    "NameError",
    "UnboundLocalError",
    "AssertionError",
    "KeyError",
    "RuntimeError",
    "AttributeError",
    "FloatingPointError",
    "NotImplementedError",
    "StopIteration",
    "RecursionError",
    "MemoryError",
    "KeyboardInterrupt",
    "SystemExit",
];

/// An enclosing scope: its names as they are while an inner one runs.
pub(crate) struct Scope<'a> {
    id: u32,
    env: HashMap<String, Bind<'a>>,
    names: HashSet<String>,
    free: HashSet<String>,
    comp_split: HashSet<String>,
}

/// An enclosing `try`: where each handler's code starts and the names it joins.
pub(crate) struct TryCx<'a> {
    /// The classes each handler names; None for bare `except:` / `BaseException`.
    handlers: Vec<Option<Vec<&'static str>>>,
    /// `blocks` outside each handler's landing block.
    depths: Vec<usize>,
    /// The try's scope in `outer` (a raise in an inlined helper joins that scope).
    scope: usize,
    names: Vec<String>,
    landings: Vec<Landing<'a>>,
}

fn has_jump(body: &[Stmt]) -> bool {
    body.iter().any(|s| match s {
        Stmt::Return(_) | Stmt::Break(_) | Stmt::Continue(_) => true,
        Stmt::If(i) => has_jump(&i.body) || i.elif_else_clauses.iter().any(|c| has_jump(&c.body)),
        Stmt::For(f) => has_jump(&f.body) || has_jump(&f.orelse),
        Stmt::While(w) => has_jump(&w.body) || has_jump(&w.orelse),
        Stmt::Try(t) => {
            has_jump(&t.body)
                || has_jump(&t.orelse)
                || has_jump(&t.finalbody)
                || t.handlers
                    .iter()
                    .any(|ast::ExceptHandler::ExceptHandler(h)| has_jump(&h.body))
        }
        _ => false,
    })
}

fn sorted(names: HashSet<String>) -> Vec<String> {
    let mut v: Vec<String> = names.into_iter().collect();
    v.sort();
    v
}

/// A value fixed at compile time (what a module-level lambda's default may be).
fn is_static(v: &Value) -> bool {
    match v {
        Value::Scalar(s) => s.cplx.is_none() && matches!(s.e, Expr::F(_) | Expr::I(_) | Expr::B(_)),
        Value::Tuple(items) | Value::List(items) => items.iter().all(is_static),
        Value::Array(items) => items
            .iter()
            .all(|s| matches!(s.e, Expr::F(_) | Expr::I(_) | Expr::B(_))),
        Value::Dead => false,
        _ => true,
    }
}

impl<'a, 'g> FnLowering<'a, 'g> {
    pub(super) fn push_scope(&mut self) {
        self.outer.push(Scope {
            id: self.scope_id,
            env: self.env.clone(),
            names: self.local_names.clone(),
            free: self.free.clone(),
            comp_split: self.comp_split.clone(),
        });
        self.next_scope += 1;
        self.scope_id = self.next_scope;
    }

    pub(super) fn pop_scope(&mut self) {
        let s = self
            .outer
            .pop()
            .expect("scopes are pushed and popped in pairs");
        self.scope_id = s.id;
        self.env = s.env;
        self.local_names = s.names;
        self.free = s.free;
        self.comp_split = s.comp_split;
    }

    fn scope_env(&self, depth: usize) -> HashMap<String, Bind<'a>> {
        if depth >= self.outer.len() {
            self.env.clone()
        } else {
            self.outer[depth].env.clone()
        }
    }

    /// What raising `cls` does here: jump to the innermost handler that catches it
    /// (storing the names it joins), else end the point with `kind`.
    pub(super) fn raise_stmts(&mut self, kind: ErrKind, cls: ExceptionClass) -> Vec<IStmt> {
        let raise = vec![IStmt::Return(Ret::Raise(kind))];
        if cls == ExceptionClass::Never || self.tries.is_empty() {
            return raise;
        }
        for t in (0..self.tries.len()).rev() {
            for h in 0..self.tries[t].handlers.len() {
                let catches = match &self.tries[t].handlers[h] {
                    None => true,
                    Some(_) if cls == ExceptionClass::Unknown => {
                        self.deferred.get_or_insert(crate::NotCompiled {
                            reason: "a raise of an exception whose class is not known, \
                                     inside try/except"
                                .into(),
                            line: self.line,
                        });
                        return raise;
                    }
                    Some(names) => names.iter().any(|n| cls.is_a(n)),
                };
                if catches {
                    return match self.jump_to_handler(t, h) {
                        Ok(s) => s,
                        Err(e) => {
                            self.deferred.get_or_insert(e);
                            raise
                        }
                    };
                }
            }
        }
        raise
    }

    fn jump_to_handler(&mut self, t: usize, h: usize) -> LowerResult<Vec<IStmt>> {
        let env = self.scope_env(self.tries[t].scope);
        let names = self.tries[t].names.clone();
        let l = std::mem::take(&mut self.tries[t].landings[h]);
        let mut landed = None;
        let (mut stmts, _) = self.branch(|fx| {
            landed = Some(fx.land_env(l, &names, &env)?);
            Ok(())
        })?;
        self.tries[t].landings[h] = landed.unwrap_or_default();
        stmts.push(IStmt::Exit(
            (self.blocks - self.tries[t].depths[h] - 1) as u32,
        ));
        Ok(stmts)
    }

    /// The class a `raise` statement raises, when it names a builtin one.
    pub(super) fn raised_class(&self, r: &ast::StmtRaise) -> ExceptionClass {
        let e = match r.exc.as_deref() {
            Some(ast::Expr::Call(c)) => &*c.func,
            Some(e) => e,
            None => return ExceptionClass::Unknown,
        };
        let ast::Expr::Name(n) = e else {
            return ExceptionClass::Unknown;
        };
        let n = n.id.as_str();
        if self.local_names.contains(n) || self.g.contains_key(n) {
            return ExceptionClass::Unknown;
        }
        match n {
            "ValueError" => ExceptionClass::Value,
            "ZeroDivisionError" => ExceptionClass::ZeroDivision,
            "OverflowError" => ExceptionClass::Overflow,
            "TypeError" => ExceptionClass::Type,
            "IndexError" => ExceptionClass::Index,
            "NameError" => ExceptionClass::Name,
            "AssertionError" => ExceptionClass::Assertion,
            _ => ExceptionClass::Unknown,
        }
    }

    /// Joins a name bound on one path (or where a flag says) with the other path: a
    /// Bool slot records where it is bound.
    pub(super) fn join_maybe(
        &mut self,
        x: Option<&Bind<'a>>,
        xo: &mut Vec<IStmt>,
        y: Option<&Bind<'a>>,
        yo: &mut Vec<IStmt>,
    ) -> LowerResult<Bind<'a>> {
        let side = |b: Option<&Bind<'a>>| match b {
            Some(Bind::Val(v)) => (Expr::B(true), Some(v.clone())),
            Some(Bind::Maybe(f, v)) => (f.clone(), Some(v.clone())),
            _ => (Expr::B(false), None),
        };
        let ((fx_, vx), (fy, vy)) = (side(x), side(y));
        let v = match (vx, vy) {
            (Some(a), Some(b)) => match self.join(&a, xo, &b, yo)? {
                Bind::Val(v) => v,
                other => return Ok(other),
            },
            // Read only where the flag holds, that is on the path that bound it.
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => return Ok(Bind::Unknown),
        };
        let flag = self.slot(Ty::Bool)?;
        xo.push(IStmt::Set(flag, fx_));
        yo.push(IStmt::Set(flag, fy));
        Ok(Bind::Maybe(Expr::Local(flag), v))
    }

    // ------------------------------------------------------------------- while

    pub(super) fn while_loop(&mut self, w: &'a ast::StmtWhile) -> LowerResult<()> {
        let mut n = 0;
        let max = self.opts.max_unroll;
        let mut next = |fx: &mut Self| -> LowerResult<bool> {
            let c = fx.cond(&w.test)?;
            match fold(c) {
                Expr::B(false) => Ok(false),
                Expr::B(true) if n >= max => {
                    fx.refuse(format!("a while loop of more than {max} iterations"))
                }
                Expr::B(true) => {
                    n += 1;
                    Ok(true)
                }
                _ => fx.refuse(
                    "a while loop whose condition depends on the point (it cannot be \
                     unrolled)"
                        .into(),
                ),
            }
        };
        self.unroll(None, &w.body, &w.orelse, &mut next)
    }

    // --------------------------------------------------------------------- try

    pub(super) fn try_stmt(&mut self, t: &'a ast::StmtTry) -> LowerResult<()> {
        if t.is_star {
            return self.refuse("try/except*".into());
        }
        if t.handlers.is_empty() {
            return self.refuse("try/finally without except".into());
        }
        if !t.finalbody.is_empty() {
            // Done exactly when every way out of the try falls through to `finally` or
            // ends the point: no return/break/continue, no enclosing handler to reach.
            let jumps = has_jump(&t.body)
                || has_jump(&t.orelse)
                || has_jump(&t.finalbody)
                || t.handlers
                    .iter()
                    .any(|ast::ExceptHandler::ExceptHandler(h)| has_jump(&h.body));
            if jumps || !self.tries.is_empty() {
                return self.refuse(
                    "try/finally with return, break or continue, or inside another try".into(),
                );
            }
        }
        let mut handlers = Vec::new();
        for ast::ExceptHandler::ExceptHandler(h) in &t.handlers {
            self.at(h);
            handlers.push(self.handler_classes(h.type_.as_deref())?);
        }
        self.at(t);
        let mut all = HashSet::new();
        collect_assigned(&t.body, &mut all);
        for ast::ExceptHandler::ExceptHandler(h) in &t.handlers {
            if let Some(n) = &h.name {
                all.insert(n.id.as_str().to_owned());
            }
            collect_assigned(&h.body, &mut all);
        }
        collect_assigned(&t.orelse, &mut all);
        let mut body_names = HashSet::new();
        collect_assigned(&t.body, &mut body_names);
        let all = sorted(all);
        let k = handlers.len();
        let b0 = self.blocks;
        self.blocks += 1 + k;
        self.tries.push(TryCx {
            handlers,
            depths: (0..k).map(|i| b0 + k - i).collect(),
            scope: self.outer.len(),
            names: sorted(body_names),
            landings: (0..k).map(|_| Landing::default()).collect(),
        });
        let mut end = Landing::default();
        let r = self.branch(|fx| {
            fx.body(&t.body)?;
            Ok(())
        });
        let cx = self.tries.pop().expect("pushed above");
        let (mut inner, done) = r?;
        // The else clause runs after the body, outside its handlers.
        if !done {
            let (more, done) = self.branch(|fx| {
                fx.body(&t.orelse)?;
                if !fx.done {
                    fx.end_try(&mut end, &all, b0)?;
                }
                Ok(())
            })?;
            let _ = done;
            inner.extend(more);
        }
        let mut block = inner;
        for (i, (l, ast::ExceptHandler::ExceptHandler(h))) in
            cx.landings.into_iter().zip(&t.handlers).enumerate()
        {
            self.blocks = b0 + k - i;
            let mut content = vec![IStmt::Block(block)];
            if l.paths > 0 {
                self.env = l.env();
                let (code, _) = self.branch(|fx| {
                    if let Some(n) = &h.name {
                        let v = Value::Unsupported("the exception object".into());
                        fx.env.insert(n.id.as_str().to_owned(), Bind::Val(v));
                    }
                    fx.body(&h.body)?;
                    if !fx.done {
                        // Python deletes the `as` name at the end of the handler.
                        if let Some(n) = &h.name {
                            fx.env.remove(n.id.as_str());
                        }
                        fx.end_try(&mut end, &all, b0)?;
                    }
                    Ok(())
                })?;
                content.extend(code);
            }
            block = content;
        }
        self.blocks = b0;
        self.emit(IStmt::Block(block));
        if end.paths > 0 {
            self.env = end.env();
            self.done = false;
            self.body(&t.finalbody)?;
        } else {
            self.done = true;
        }
        Ok(())
    }

    /// This path leaves the try statement (its block starts at `b0`).
    fn end_try(&mut self, end: &mut Landing<'a>, names: &[String], b0: usize) -> LowerResult<()> {
        let env = self.env.clone();
        let l = std::mem::take(end);
        *end = self.land_env(l, names, &env)?;
        self.emit(IStmt::Exit((self.blocks - b0 - 1) as u32));
        self.done = true;
        Ok(())
    }

    fn handler_classes(
        &mut self,
        ty: Option<&ast::Expr>,
    ) -> LowerResult<Option<Vec<&'static str>>> {
        let Some(ty) = ty else {
            return Ok(None);
        };
        let elts: Vec<&ast::Expr> = match ty {
            ast::Expr::Tuple(t) => t.elts.iter().collect(),
            e => vec![e],
        };
        let mut out = Vec::new();
        for e in elts {
            let ast::Expr::Name(n) = e else {
                return self.refuse(
                    "an except clause naming something other than a builtin exception".into(),
                );
            };
            let n = n.id.as_str();
            if self.local_names.contains(n) || self.g.contains_key(n) {
                return self.refuse(format!("an except clause naming {n}, which is rebound"));
            }
            if n == "BaseException" {
                // Everything the compiled tier raises is an Exception (see HANDLER_NAMES).
                return Ok(None);
            }
            match HANDLER_NAMES.iter().find(|h| **h == n) {
                Some(h) => out.push(*h),
                None => return self.refuse(format!("an except clause naming {n}")),
            }
        }
        Ok(Some(out))
    }

    // ------------------------------------------------------------------ lambda

    pub(super) fn lambda(&mut self, l: &'a ast::ExprLambda) -> LowerResult<Value<'a>> {
        let mut defaults = Vec::new();
        if let Some(p) = &l.parameters {
            if p.vararg.is_some() || p.kwarg.is_some() || !p.kwonlyargs.is_empty() {
                return self
                    .refuse("a lambda with *args, **kwargs or keyword-only parameters".into());
            }
            for a in p.posonlyargs.iter().chain(p.args.iter()) {
                defaults.push(match &a.default {
                    // Evaluated now, where the lambda is defined, as in Python.
                    Some(d) => {
                        let v = self.expr(d)?;
                        if self.scope_id == 0 && !is_static(&v) {
                            return self.refuse(
                                "a module-level lambda default that is not a constant".into(),
                            );
                        }
                        Some(v)
                    }
                    None => None,
                });
            }
        }
        Ok(Value::Lambda(Rc::new(Lambda {
            node: l,
            defaults,
            scope: self.scope_id,
        })))
    }

    pub(super) fn lambda_call(
        &mut self,
        lam: Rc<Lambda<'a>>,
        c: &'a ast::ExprCall,
    ) -> LowerResult<Value<'a>> {
        if self.inline.len() >= MAX_INLINE_DEPTH {
            return self.refuse(format!(
                "lambdas and helpers nested more than {MAX_INLINE_DEPTH} deep (a recursive call whose depth is not decided at compile time?)"
            ));
        }
        let params: Vec<String> = lam
            .node
            .parameters
            .iter()
            .flat_map(|p| p.posonlyargs.iter().chain(p.args.iter()))
            .map(|a| a.parameter.name.id.as_str().to_owned())
            .collect();
        let mut bound = match self.bind_args(&params, c)? {
            Ok(b) => b,
            Err(type_error) => return Ok(type_error),
        };
        for (i, b) in bound.iter_mut().enumerate() {
            if b.is_none() {
                match &lam.defaults[i] {
                    Some(d) => *b = Some(d.clone()),
                    None => return Ok(self.raise_now(ErrKind::Type)),
                }
            }
        }
        // The defining scope's names as they are now (closures read cells at call time).
        let (denv, dnames, dfree) = if lam.scope == 0 {
            (HashMap::new(), HashSet::new(), HashSet::new())
        } else if lam.scope == self.scope_id {
            (
                self.env.clone(),
                self.local_names.clone(),
                self.free.clone(),
            )
        } else {
            match self.outer.iter().find(|s| s.id == lam.scope) {
                Some(s) => (s.env.clone(), s.names.clone(), s.free.clone()),
                None => {
                    return self.refuse("a lambda called outside the scope that defined it".into())
                }
            }
        };
        self.push_scope();
        self.env.clear();
        self.local_names.clear();
        self.free.clear();
        for n in dnames.iter().chain(dfree.iter()) {
            if params.contains(n) {
                continue;
            }
            self.local_names.insert(n.clone());
            self.free.insert(n.clone());
            if let Some(b) = denv.get(n) {
                self.env.insert(n.clone(), b.clone());
            }
        }
        for (p, v) in params.iter().zip(bound) {
            self.local_names.insert(p.clone());
            self.env
                .insert(p.clone(), Bind::Val(v.unwrap_or(Value::None)));
        }
        let saved_loops = std::mem::take(&mut self.loops);
        let saved_line = self.line;
        self.inline.push(Inline {
            block_depth: self.blocks,
            result: None,
            name: "<lambda>".into(),
        });
        let r = self.expr(&lam.node.body);
        self.inline.pop();
        self.pop_scope();
        self.loops = saved_loops;
        self.line = saved_line;
        r
    }

    // ----------------------------------------------------------------- strings

    /// `==`, `!=`, `in` with a string: decided now (strings never reach run time).
    pub(super) fn str_cmp(
        &mut self,
        op: CmpOp,
        l: &Value<'a>,
        r: &Value<'a>,
    ) -> LowerResult<(Expr, PyTy)> {
        let b = match (op, l, r) {
            (CmpOp::Eq | CmpOp::NotEq, Value::Str(a), Value::Str(b)) => {
                (a == b) == (op == CmpOp::Eq)
            }
            // A string never equals a number or None.
            (
                CmpOp::Eq | CmpOp::NotEq,
                Value::Str(_),
                Value::Scalar(_) | Value::None | Value::Tuple(_) | Value::List(_),
            )
            | (
                CmpOp::Eq | CmpOp::NotEq,
                Value::Scalar(_) | Value::None | Value::Tuple(_) | Value::List(_),
                Value::Str(_),
            ) => op == CmpOp::NotEq,
            (CmpOp::In | CmpOp::NotIn, Value::Str(a), Value::Str(b)) => {
                b.contains(a.as_str()) == (op == CmpOp::In)
            }
            _ => {
                return self.refuse(format!(
                    "a string in a comparison {} with a {}",
                    l.kind(),
                    r.kind()
                ))
            }
        };
        Ok((Expr::B(b), PyTy::Bool))
    }
}
