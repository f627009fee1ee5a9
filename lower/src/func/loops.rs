//! `for` loops, unrolled over sequences known at compile time, and the landings where
//! `break`/`continue` paths (and raises caught by a handler) join their names.

use std::collections::{HashMap, HashSet};

use ruff_python_ast::{self as ast, Stmt};
use stpr_ir::{Expr, Stmt as IStmt};

use super::{collect_assigned, collect_targets, relabel, Bind, FnLowering, Landing, LoopCx};
use crate::value::{PyTy, Scalar, Value};
use crate::LowerResult;

impl<'a, 'g> FnLowering<'a, 'g> {
    pub(super) fn for_loop(&mut self, f: &'a ast::StmtFor) -> LowerResult<()> {
        if f.is_async {
            return self.refuse("async for".into());
        }
        let items = self.iteration_items(&f.iter)?;
        if items.len() > self.opts.max_unroll {
            return self.refuse(format!(
                "a loop of {} iterations (more than {})",
                items.len(),
                self.opts.max_unroll
            ));
        }
        let mut items = items.into_iter();
        let mut next = |fx: &mut Self| -> LowerResult<bool> {
            match items.next() {
                Some(item) => fx.assign(&f.target, item).map(|_| true),
                None => Ok(false),
            }
        };
        self.unroll(Some(&f.target), &f.body, &f.orelse, &mut next)
    }

    /// An unrolled loop: `next` starts each iteration (binding the target, or testing a
    /// `while` condition) and says whether there is one.
    pub(super) fn unroll(
        &mut self,
        target: Option<&'a ast::Expr>,
        body: &'a [Stmt],
        orelse: &'a [Stmt],
        next: &mut dyn FnMut(&mut Self) -> LowerResult<bool>,
    ) -> LowerResult<()> {
        let (has_brk, has_cont) = loop_exits(body);
        if !has_brk && !has_cont {
            loop {
                if self.done {
                    return Ok(());
                }
                if !next(self)? {
                    break;
                }
                self.body(body)?;
            }
            if !self.done {
                self.body(orelse)?;
            }
            return Ok(());
        }
        self.exit_loop(target, body, orelse, next, has_brk, has_cont)
    }

    /// A loop with break/continue: `Block { for each item: target = item;
    /// Block { body } ; else-body }`, the blocks being where `break` and `continue`
    /// exit to. Names rebound in the loop join in slots at each block's end.
    fn exit_loop(
        &mut self,
        target: Option<&'a ast::Expr>,
        body: &'a [Stmt],
        orelse: &'a [Stmt],
        next: &mut dyn FnMut(&mut Self) -> LowerResult<bool>,
        has_brk: bool,
        has_cont: bool,
    ) -> LowerResult<()> {
        let mut names = HashSet::new();
        if let Some(t) = target {
            collect_targets(t, &mut names);
        }
        collect_assigned(body, &mut names);
        collect_assigned(orelse, &mut names);
        let mut names: Vec<String> = names.into_iter().collect();
        names.sort();
        let b0 = self.blocks;
        if has_brk {
            self.blocks += 1;
        }
        self.loops.push(LoopCx {
            brk_depth: b0,
            cont_depth: 0,
            names,
            brk: Landing::default(),
            cont: Landing::default(),
        });
        let r = self.branch(|fx| {
            loop {
                if fx.done {
                    break;
                }
                if !next(fx)? {
                    break;
                }
                if !has_cont {
                    fx.body(body)?;
                    continue;
                }
                let idx = fx.loops.len() - 1;
                fx.loops[idx].cont_depth = fx.blocks;
                fx.loops[idx].cont = Landing::default();
                fx.blocks += 1;
                let r = fx.branch(|fx| {
                    fx.body(body)?;
                    if !fx.done && fx.loops[idx].cont.paths > 0 {
                        fx.land(false)?;
                    }
                    Ok(())
                });
                fx.blocks -= 1;
                let (body, done) = r?;
                fx.emit(IStmt::Block(body));
                let cont = std::mem::take(&mut fx.loops[idx].cont);
                if cont.paths > 0 {
                    fx.env = cont.env();
                    fx.done = false;
                } else {
                    fx.done = done;
                }
            }
            if !fx.done {
                // A break in the else clause leaves the enclosing loop, not this one.
                let me = fx.loops.pop();
                let r = fx.body(orelse);
                fx.loops.extend(me);
                r?;
            }
            let idx = fx.loops.len() - 1;
            if !fx.done && fx.loops[idx].brk.paths > 0 {
                fx.land(true)?;
            }
            Ok(())
        });
        if has_brk {
            self.blocks -= 1;
        }
        let cx = self.loops.pop();
        let (body, done) = r?;
        let brk = cx.map(|c| c.brk).unwrap_or_default();
        if has_brk {
            self.emit(IStmt::Block(body));
        } else {
            self.out.extend(body);
        }
        if brk.paths > 0 {
            self.env = brk.env();
            self.done = false;
        } else {
            self.done = done;
        }
        Ok(())
    }

    /// This path leaves for the loop's break (or continue) landing: its values of the
    /// loop's names go to the landing's slots.
    pub(super) fn land(&mut self, brk: bool) -> LowerResult<()> {
        let idx = self.loops.len() - 1;
        let cx = &mut self.loops[idx];
        let l = std::mem::take(if brk { &mut cx.brk } else { &mut cx.cont });
        let names = cx.names.clone();
        let env = self.env.clone();
        let l = self.land_env(l, &names, &env)?;
        let cx = &mut self.loops[idx];
        *(if brk { &mut cx.brk } else { &mut cx.cont }) = l;
        Ok(())
    }

    /// One more path to landing `l`, with `env` the names of the landing's scope.
    pub(super) fn land_env(
        &mut self,
        mut l: Landing<'a>,
        names: &[String],
        env: &HashMap<String, Bind<'a>>,
    ) -> LowerResult<Landing<'a>> {
        if l.paths == 0 {
            l.base = env.clone();
        }
        for n in names {
            let cur = env.get(n).cloned();
            let lit = match &cur {
                Some(Bind::Val(Value::Scalar(s)))
                    if s.cplx.is_none() && matches!(s.e, Expr::F(_) | Expr::I(_) | Expr::B(_)) =>
                {
                    Some(s.clone())
                }
                _ => None,
            };
            match lit {
                // Compared as bits: -0.0 and 0.0 differ, NaN is itself.
                Some(s) if l.paths == 0 => {
                    l.constants.insert(n.clone(), s);
                }
                Some(s)
                    if l.constants
                        .get(n)
                        .is_some_and(|k| k.ty == s.ty && k.e.same(&s.e)) => {}
                _ => {
                    l.constants.remove(n);
                }
            }
            let new = if l.paths == 0 {
                match cur {
                    // An expression that always raised: this path never gets here at
                    // run time, a later path gives the shape.
                    Some(Bind::Val(Value::Dead)) => Some(Bind::Val(Value::Dead)),
                    Some(Bind::Val(v)) => Some(self.new_landing_bind(&v)?),
                    other => other,
                }
            } else {
                match (l.names.get(n), cur) {
                    (None, None) => None,
                    (Some(Bind::Conflict), _) | (_, Some(Bind::Conflict)) => Some(Bind::Conflict),
                    (Some(Bind::Val(d)), Some(Bind::Val(Value::Dead))) => {
                        Some(Bind::Val(d.clone()))
                    }
                    (Some(Bind::Val(Value::Dead)), Some(Bind::Val(v))) => {
                        Some(self.new_landing_bind(&v)?)
                    }
                    (Some(Bind::Val(d)), Some(Bind::Val(v))) => {
                        let d = d.clone();
                        Some(if self.store_landing_bind(&d, &v)? {
                            Bind::Val(d)
                        } else {
                            Bind::Conflict
                        })
                    }
                    _ => Some(Bind::Unknown),
                }
            };
            match new {
                Some(b) => {
                    l.names.insert(n.clone(), b);
                }
                None => {
                    l.names.remove(n);
                }
            }
        }
        l.paths += 1;
        Ok(l)
    }

    /// A name's binding at a landing, made from the first path that gives it a value:
    /// numbers get slots (this path stores `v` in them); modules and functions stay.
    fn new_landing_bind(&mut self, v: &Value<'a>) -> LowerResult<Bind<'a>> {
        if matches!(
            v,
            Value::Module(_)
                | Value::Builtin(_)
                | Value::User(_)
                | Value::Unsupported(_)
                | Value::Str(_)
                | Value::Lambda(_)
        ) {
            return Ok(Bind::Val(v.clone()));
        }
        if !slotable(v) {
            return Ok(Bind::Conflict);
        }
        let shape = self.fresh_like(v)?;
        self.store_into(&shape, v)?;
        Ok(Bind::Val(relabel(shape)))
    }

    /// A later path's value `v` into the landing's binding `d`: stored in its slots, or
    /// the same module or function; false when it does not fit (the name conflicts).
    fn store_landing_bind(&mut self, d: &Value<'a>, v: &Value<'a>) -> LowerResult<bool> {
        Ok(match (d, v) {
            (Value::Module(p), Value::Module(q)) => p == q,
            (Value::Builtin(p), Value::Builtin(q)) => p == q,
            (Value::User(p), Value::User(q)) => std::ptr::eq(*p, *q),
            (Value::Unsupported(p), Value::Unsupported(q)) => p == q,
            (Value::Str(p), Value::Str(q)) => p == q,
            (Value::Lambda(p), Value::Lambda(q)) => std::rc::Rc::ptr_eq(p, q),
            (
                Value::Module(_)
                | Value::Builtin(_)
                | Value::User(_)
                | Value::Unsupported(_)
                | Value::Str(_)
                | Value::Lambda(_),
                _,
            ) => false,
            _ => self.store_into(d, v)?,
        })
    }

    /// The values a `for` iterates over, all known now: literal tuples and lists (or
    /// names bound to them), numpy arrays, `range` with constant arguments, and
    /// `enumerate`/`zip` of those.
    pub(super) fn iteration_items(&mut self, it: &'a ast::Expr) -> LowerResult<Vec<Value<'a>>> {
        if let ast::Expr::Call(c) = it {
            if let ast::Expr::Name(n) = &*c.func {
                let name = n.id.as_str();
                if matches!(self.lookup_global(name), Some(Value::Builtin(_)) | None)
                    && !self.local_names.contains(name)
                {
                    match name {
                        "range" => return self.range_items(c),
                        "enumerate"
                            if c.arguments.args.len() == 1 && c.arguments.keywords.is_empty() =>
                        {
                            let inner = self.iteration_items(&c.arguments.args[0])?;
                            return Ok(inner
                                .into_iter()
                                .enumerate()
                                .map(|(i, v)| {
                                    Value::Tuple(vec![
                                        Value::Scalar(Scalar::new(PyTy::Int, Expr::I(i as i64))),
                                        v,
                                    ])
                                })
                                .collect());
                        }
                        "zip" if c.arguments.keywords.is_empty() => {
                            let mut lists = Vec::new();
                            for a in c.arguments.args.iter() {
                                lists.push(self.iteration_items(a)?);
                            }
                            let n = lists.iter().map(|l| l.len()).min().unwrap_or(0);
                            return Ok((0..n)
                                .map(|i| Value::Tuple(lists.iter().map(|l| l[i].clone()).collect()))
                                .collect());
                        }
                        _ => {}
                    }
                }
            }
        }
        match self.expr(it)? {
            Value::Tuple(items) | Value::List(items) => Ok(items),
            Value::Dead => Ok(Vec::new()),
            Value::Array(items) => Ok(items.into_iter().map(Value::Scalar).collect()),
            other => self.refuse(format!(
                "a for loop over a {} (only literal sequences and constant ranges)",
                other.kind()
            )),
        }
    }

    fn range_items(&mut self, c: &'a ast::ExprCall) -> LowerResult<Vec<Value<'a>>> {
        let mut args = Vec::new();
        for a in c.arguments.args.iter() {
            match self.expr(a)? {
                Value::Scalar(s) if s.const_i64().is_some() => {
                    args.push(s.const_i64().unwrap_or(0))
                }
                _ => {
                    return self.refuse("range() with arguments that are not constant ints".into())
                }
            }
        }
        let (start, stop, step) = match args[..] {
            [n] => (0, n, 1),
            [a, b] => (a, b, 1),
            [a, b, s] if s != 0 => (a, b, s),
            _ => return self.refuse("range() with these arguments".into()),
        };
        let mut out = Vec::new();
        let mut i = start;
        while (step > 0 && i < stop) || (step < 0 && i > stop) {
            if out.len() > self.opts.max_unroll {
                return self.refuse(format!(
                    "a loop of more than {} iterations",
                    self.opts.max_unroll
                ));
            }
            out.push(Value::Scalar(Scalar::new(PyTy::Int, Expr::I(i))));
            i = match i.checked_add(step) {
                Some(v) => v,
                None => break,
            };
        }
        Ok(out)
    }
}

/// Whether `body` (a loop's body) has a `break` / `continue` of its own loop: inside
/// `if`s and inner loops' `else` clauses, not inside inner loops' bodies.
fn loop_exits(body: &[Stmt]) -> (bool, bool) {
    let (mut brk, mut cont) = (false, false);
    let mut see = |(b, c): (bool, bool)| {
        brk |= b;
        cont |= c;
    };
    for s in body {
        match s {
            Stmt::Break(_) => see((true, false)),
            Stmt::Continue(_) => see((false, true)),
            Stmt::If(i) => {
                see(loop_exits(&i.body));
                for c in &i.elif_else_clauses {
                    see(loop_exits(&c.body));
                }
            }
            Stmt::For(f) => see(loop_exits(&f.orelse)),
            Stmt::While(w) => see(loop_exits(&w.orelse)),
            Stmt::Try(t) => {
                see(loop_exits(&t.body));
                for ast::ExceptHandler::ExceptHandler(h) in &t.handlers {
                    see(loop_exits(&h.body));
                }
                see(loop_exits(&t.orelse));
                see(loop_exits(&t.finalbody));
            }
            _ => {}
        }
    }
    (brk, cont)
}

/// A value that can live in slots (what a join can store).
fn slotable(v: &Value) -> bool {
    match v {
        Value::Scalar(s) => s.cplx.is_none(),
        Value::Tuple(items) | Value::List(items) => items.iter().all(slotable),
        Value::Array(_) | Value::None => true,
        _ => false,
    }
}
