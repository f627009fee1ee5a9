//! List comprehensions and generator expressions over static iterables, unrolled at
//! compile time like `for` loops, with Python's evaluation order kept exactly.

use ruff_python_ast::{self as ast, CmpOp, Operator};
use stpr_ir::{BinOp, ErrKind, Expr, Stmt as IStmt, Ty, UnOp};

use super::{fold, FnLowering};
use crate::value::{PyTy, Scalar, Value};
use crate::{builtins, LowerResult};

/// Most elements of one comprehension (all `for` clauses together).
const MAX_LEAVES: usize = 1024;

/// What the unrolled comprehension feeds.
enum Sink<'a> {
    /// any() (`stop_on` true) or all() (`stop_on` false) over a generator: `r` holds
    /// the result so far; later items run only while it is undecided.
    Short {
        r: stpr_ir::Slot,
        stop_on: bool,
        /// What `r` is known to hold here at compile time (None: only at run time).
        known: Option<bool>,
    },
    /// Every element, in order, with the condition under which it is in the list.
    List(Vec<(Expr, Value<'a>)>),
}

/// A materialized comprehension: its elements, each present where its guard holds.
pub(crate) struct Guarded<'a>(pub Vec<(Expr, Value<'a>)>);

impl<'a> Guarded<'a> {
    fn is_static(&self) -> bool {
        self.0.iter().all(|(g, _)| *g == Expr::B(true))
    }
    /// The elements as a Python list (what a list comprehension builds).
    fn into_list(self) -> Value<'a> {
        Value::List(self.0.into_iter().map(|(_, v)| v).collect())
    }
}

fn and(a: Expr, b: Expr) -> Expr {
    fold(Expr::Bin(BinOp::BAnd, Box::new(a), Box::new(b)))
}

impl<'a, 'g> FnLowering<'a, 'g> {
    /// `[elt for ...]` as a value: a tuple when no `if` depends on the point.
    pub(super) fn list_comp(&mut self, lc: &'a ast::ExprListComp) -> LowerResult<Value<'a>> {
        let g = self.materialize(&lc.elt, &lc.generators, true)?;
        if !g.is_static() {
            return self.refuse(
                "a list comprehension whose `if` depends on the point, used other than as \
                 the argument of any/all/min/max/sum/len"
                    .into(),
            );
        }
        Ok(g.into_list())
    }

    /// `any/all/min/max/sum/len` of a comprehension; None when `c` is not such a call.
    pub(super) fn comp_call(
        &mut self,
        name: &'static str,
        c: &'a ast::ExprCall,
    ) -> LowerResult<Option<Value<'a>>> {
        if !matches!(name, "any" | "all" | "min" | "max" | "sum" | "len")
            || !c.arguments.keywords.is_empty()
        {
            return Ok(None);
        }
        let args = &c.arguments.args;
        let n_ok = args.len() == 1 || (name == "sum" && args.len() == 2);
        let (elt, gens, lazy) = match args.first() {
            Some(ast::Expr::Generator(g)) if n_ok => (&*g.elt, &g.generators[..], true),
            Some(ast::Expr::ListComp(l)) if n_ok => (&*l.elt, &l.generators[..], false),
            _ => return Ok(None),
        };
        if lazy && name == "len" {
            // A generator has no len(): TypeError, after its first iterable ran.
            self.comp_items(&gens[0])?;
            return Ok(Some(self.raise_now(ErrKind::Type)));
        }
        if lazy && (name == "any" || name == "all") {
            return self.short_circuit(name == "any", elt, gens).map(Some);
        }
        // Everything else consumes every element: evaluating them all first, in order,
        // raises exactly when Python's interleaved evaluation would.
        let items = self.materialize(elt, gens, !lazy)?;
        let start = match args.get(1) {
            Some(s) => Some(self.expr(s)?),
            None => None,
        };
        if items.is_static() {
            let mut a = vec![items.into_list()];
            a.extend(start);
            return builtins::call(self, name, a, Vec::new()).map(Some);
        }
        let r = match name {
            "any" | "all" => self.guarded_any_all(name == "any", items)?,
            "len" => self.guarded_len(items)?,
            "sum" => self.guarded_sum(items, start)?,
            _ => self.guarded_min_max(name == "max", items)?,
        };
        Ok(Some(r))
    }

    /// Unrolls the clauses into a list of guarded elements (eager, in order).
    /// `list`: a list comprehension (inlined from Python 3.12 on), not a generator.
    fn materialize(
        &mut self,
        elt: &'a ast::Expr,
        gens: &'a [ast::Comprehension],
        list: bool,
    ) -> LowerResult<Guarded<'a>> {
        let mut sink = Sink::List(Vec::new());
        self.comprehension(elt, gens, list, &mut sink)?;
        match sink {
            Sink::List(items) => Ok(Guarded(items)),
            Sink::Short { .. } => unreachable!(),
        }
    }

    /// any()/all() of a generator: an element (and its `if`s) runs only while no
    /// earlier element decided the result, so later errors do not happen.
    fn short_circuit(
        &mut self,
        any: bool,
        elt: &'a ast::Expr,
        gens: &'a [ast::Comprehension],
    ) -> LowerResult<Value<'a>> {
        let r = self.slot(Ty::Bool)?;
        self.emit(IStmt::Set(r, Expr::B(!any)));
        let mut sink = Sink::Short {
            r,
            stop_on: any,
            known: Some(!any),
        };
        self.comprehension(elt, gens, false, &mut sink)?;
        let Sink::Short { known, .. } = sink else {
            unreachable!()
        };
        let e = match known {
            Some(k) => Expr::B(k),
            None => Expr::Local(r),
        };
        Ok(Value::Scalar(Scalar::new(PyTy::Bool, e)))
    }

    /// The comprehension's own scope: its targets are local to it and do not leak; the
    /// first iterable is evaluated outside it, as in Python.
    fn comprehension(
        &mut self,
        elt: &'a ast::Expr,
        gens: &'a [ast::Comprehension],
        list: bool,
        sink: &mut Sink<'a>,
    ) -> LowerResult<()> {
        let Some(first) = gens.first() else {
            return self.refuse("a comprehension without a for clause".into());
        };
        let items = self.comp_items(first)?;
        // Its own scope (what a handler or a lambda outside it reads is the function's).
        self.push_scope();
        let mut targets = std::collections::HashSet::new();
        for g in gens {
            super::collect_targets(&g.target, &mut targets);
        }
        // CPython 3.11 runs a comprehension as a function of its own: a name of the
        // enclosing function read in it is a free variable there, and reading it
        // unbound is a NameError, not an UnboundLocalError.
        let enclosing: Vec<String> = self.local_names.iter().cloned().collect();
        if list {
            self.comp_split.extend(enclosing.iter().cloned());
        }
        self.free.extend(enclosing);
        for t in targets {
            self.env.remove(&t);
            self.free.remove(&t);
            self.comp_split.remove(&t);
            self.local_names.insert(t);
        }
        let mut leaves = 0;
        let r = self.clause(elt, gens, 0, Some(items), Expr::B(true), sink, &mut leaves);
        self.pop_scope();
        r
    }

    fn comp_items(&mut self, g: &'a ast::Comprehension) -> LowerResult<Vec<Value<'a>>> {
        if g.is_async {
            return self.refuse("async comprehension".into());
        }
        let items = self.iteration_items(&g.iter)?;
        if items.len() > self.opts.max_unroll {
            return self.refuse(format!(
                "a comprehension over {} items (more than {})",
                items.len(),
                self.opts.max_unroll
            ));
        }
        Ok(items)
    }

    /// Clause `i` for each of its items: bind the target, test the `if`s (each only
    /// when the ones before it held), then the next clause or the element.
    #[allow(clippy::too_many_arguments)]
    fn clause(
        &mut self,
        elt: &'a ast::Expr,
        gens: &'a [ast::Comprehension],
        i: usize,
        items: Option<Vec<Value<'a>>>,
        path: Expr,
        sink: &mut Sink<'a>,
        leaves: &mut usize,
    ) -> LowerResult<()> {
        let g = &gens[i];
        let items = match items {
            Some(v) => v,
            None => self.comp_items(g)?,
        };
        for item in items {
            if self.stmts_emitted > self.opts.max_stmts {
                return self.refuse(format!(
                    "more than {} IR statements after inlining and unrolling",
                    self.opts.max_stmts
                ));
            }
            // The result is decided: Python stops iterating here.
            let guard = match sink {
                Sink::Short {
                    r, stop_on, known, ..
                } => match known {
                    Some(k) if *k == *stop_on => return Ok(()),
                    Some(_) => None,
                    None if *stop_on => Some(Expr::Un(UnOp::Not, Box::new(Expr::Local(*r)))),
                    None => Some(Expr::Local(*r)),
                },
                Sink::List(_) => None,
            };
            let step = |fx: &mut Self, sink: &mut Sink<'a>| -> LowerResult<()> {
                fx.assign(&g.target, item)?;
                let mut c = Expr::B(true);
                for test in &g.ifs {
                    c = fx.lazy(c, true, |fx| fx.cond(test))?;
                    c = fx.val(PyTy::Bool, c)?.e;
                }
                if c == Expr::B(false) {
                    return Ok(());
                }
                let mut inner =
                    |fx: &mut Self, sink: &mut Sink<'a>, path: Expr| -> LowerResult<()> {
                        if i + 1 < gens.len() {
                            fx.clause(elt, gens, i + 1, None, path, sink, leaves)
                        } else {
                            *leaves += 1;
                            if *leaves > MAX_LEAVES {
                                return fx.refuse(format!(
                                    "a comprehension of more than {MAX_LEAVES} elements"
                                ));
                            }
                            fx.leaf(elt, path, sink)
                        }
                    };
                if c == Expr::B(true) {
                    return inner(fx, sink, path.clone());
                }
                let p = and(path.clone(), c.clone());
                let (body, _) = fx.branch(|fx| inner(fx, sink, p))?;
                fx.emit(IStmt::If(c, body, vec![]));
                Ok(())
            };
            match guard {
                None => step(self, sink)?,
                Some(gd) => {
                    let (body, _) = self.branch(|fx| step(fx, sink))?;
                    self.emit(IStmt::If(gd, body, vec![]));
                }
            }
        }
        Ok(())
    }

    fn leaf(&mut self, elt: &'a ast::Expr, path: Expr, sink: &mut Sink<'a>) -> LowerResult<()> {
        let v = self.expr(elt)?;
        match sink {
            Sink::List(items) => items.push((path, v)),
            Sink::Short { r, stop_on, known } => {
                let t = self.truth(&v)?;
                let t = self.val(PyTy::Bool, t)?.e;
                // A falsy element (truthy for all()) leaves the result as it was.
                if t == Expr::B(!*stop_on) {
                    return Ok(());
                }
                self.emit(IStmt::Set(*r, t.clone()));
                let unconditional = path == Expr::B(true) && known.is_some();
                *known = match t {
                    Expr::B(k) if unconditional => Some(k),
                    _ => None,
                };
            }
        }
        Ok(())
    }

    // ------------------------------------------- reductions of guarded elements

    fn guarded_any_all(&mut self, any: bool, items: Guarded<'a>) -> LowerResult<Value<'a>> {
        let mut acc = Expr::B(!any);
        for (g, v) in items.0 {
            let t = self.truth(&v)?;
            // Elements were all evaluated already: truth is pure, no short circuit needed.
            let e = if any {
                Expr::Bin(BinOp::BOr, Box::new(acc), Box::new(and(g, t)))
            } else {
                let skip = Expr::Un(UnOp::Not, Box::new(g));
                let ok = Expr::Bin(BinOp::BOr, Box::new(skip), Box::new(t));
                Expr::Bin(BinOp::BAnd, Box::new(acc), Box::new(ok))
            };
            acc = self.val(PyTy::Bool, e)?.e;
        }
        Ok(Value::Scalar(Scalar::new(PyTy::Bool, acc)))
    }

    fn guarded_len(&mut self, items: Guarded<'a>) -> LowerResult<Value<'a>> {
        let mut acc = Expr::I(0);
        for (g, _) in items.0 {
            let one = Expr::Un(UnOp::BToI, Box::new(g));
            acc = self
                .val(
                    PyTy::Int,
                    Expr::Bin(BinOp::IAdd, Box::new(acc), Box::new(one)),
                )?
                .e;
        }
        let mut s = Scalar::new(PyTy::Int, acc);
        s.nonneg = true;
        Ok(Value::Scalar(s))
    }

    /// sum(): `start + e0 + e1 + ...` left to right (CPython 3.11's sum is plain
    /// addition; 3.12 compensates float sums), each addition only where its element is.
    fn guarded_sum(
        &mut self,
        items: Guarded<'a>,
        start: Option<Value<'a>>,
    ) -> LowerResult<Value<'a>> {
        let mut acc = start.unwrap_or(Value::Scalar(Scalar::new(PyTy::Int, Expr::I(0))));
        for (g, v) in items.0 {
            if g == Expr::B(true) {
                acc = self.binop(Operator::Add, acc, v)?;
                continue;
            }
            let Value::Scalar(a) = acc.clone() else {
                return self.refuse("sum() of something other than numbers".into());
            };
            let mut nv = None;
            let (mut body, _) = self.branch(|fx| {
                nv = Some(fx.binop(Operator::Add, acc.clone(), v)?);
                Ok(())
            })?;
            let n = match nv {
                Some(Value::Scalar(n)) if n.ty == a.ty && n.cplx.is_none() && a.cplx.is_none() => n,
                Some(Value::Scalar(n)) => {
                    return self.refuse(format!(
                        "sum() over a filtered sequence whose result is a {} or a {} \
                         depending on the point",
                        a.ty.name(),
                        n.ty.name()
                    ))
                }
                _ => return self.refuse("sum() of something other than numbers".into()),
            };
            let s = self.slot(a.ty.ir())?;
            self.emit(IStmt::Set(s, a.e.clone()));
            body.push(IStmt::Set(s, n.e.clone()));
            self.emit(IStmt::If(g, body, vec![]));
            acc = Value::Scalar(Scalar {
                nonneg: a.nonneg && n.nonneg,
                ..Scalar::new(a.ty, Expr::Local(s))
            });
        }
        Ok(acc)
    }

    /// min()/max(): the first present element, then `e < best` (`e > best`) replaces
    /// it; ValueError when no element is present.
    fn guarded_min_max(&mut self, is_max: bool, items: Guarded<'a>) -> LowerResult<Value<'a>> {
        let mut guards = Vec::new();
        let mut scalars = Vec::new();
        for (g, v) in items.0 {
            match v {
                Value::Scalar(s) if s.cplx.is_none() => scalars.push(s),
                Value::Scalar(_) => {
                    return self.refuse("min/max of a possibly complex number".into())
                }
                other => return self.refuse(format!("min/max over a {}", other.kind())),
            }
            guards.push(g);
        }
        if scalars.is_empty() {
            return Ok(self.raise_now(ErrKind::Value));
        }
        let ty = builtins::unify_minmax(self, &scalars)?;
        let best = self.slot(ty.ir())?;
        let have = self.slot(Ty::Bool)?;
        self.emit(IStmt::Set(have, Expr::B(false)));
        let best_s = Scalar::new(ty, Expr::Local(best));
        let op = if is_max { CmpOp::Gt } else { CmpOp::Lt };
        let mut known = Some(false);
        let mut nonneg = true;
        for (g, s) in guards.into_iter().zip(scalars) {
            nonneg &= s.nonneg;
            let (mut body, _) = self.branch(|fx| {
                let first = IStmt::Set(best, s.e.clone());
                if known == Some(false) {
                    fx.emit(first);
                    return Ok(());
                }
                let (mut upd, _) = fx.branch(|fx| {
                    let (c, _) = fx.cmp(
                        op,
                        &Value::Scalar(s.clone()),
                        &Value::Scalar(best_s.clone()),
                    )?;
                    let e = Expr::Select(
                        Box::new(c),
                        Box::new(s.e.clone()),
                        Box::new(best_s.e.clone()),
                    );
                    fx.emit(IStmt::Set(best, e));
                    Ok(())
                })?;
                if known == Some(true) {
                    fx.out.append(&mut upd);
                } else {
                    fx.emit(IStmt::If(Expr::Local(have), upd, vec![first]));
                }
                Ok(())
            })?;
            body.push(IStmt::Set(have, Expr::B(true)));
            if g == Expr::B(true) {
                self.out.append(&mut body);
                known = Some(true);
            } else {
                self.emit(IStmt::If(g, body, vec![]));
                if known == Some(false) {
                    known = None;
                }
            }
        }
        if known != Some(true) {
            self.check(
                Expr::Un(UnOp::Not, Box::new(Expr::Local(have))),
                ErrKind::Value,
            );
        }
        Ok(Value::Scalar(Scalar { nonneg, ..best_s }))
    }
}
