//! Lowering of function bodies: the per-function context (names and their bindings,
//! the IR emitted so far, slots, enclosing loops, inlined helpers and `try`s), its
//! primitives, and the entry points for the predicate, the bounding-box function and
//! module-level assignments. Statements, loops, expressions, arithmetic and calls are
//! lowered in the submodules.

use std::collections::{HashMap, HashSet};

use ruff_python_ast::{self as ast, Stmt};
use ruff_text_size::Ranged;
use stpr_ir::{ErrKind, Expr, Func, Ret, Slot, Stmt as IStmt, Ty};

use crate::value::{PyTy, Scalar, Value};
use crate::{Globals, LowerResult, NotCompiled, Src};

mod arithmetic;
mod calls;
mod comp;
mod expressions;
mod flow;
mod loops;
mod statements;

pub(crate) use arithmetic::{as_int, fold};
use flow::{ExceptionClass, Scope, TryCx};

/// What the lowering accepts beyond plain Python + math.
#[derive(Clone, Debug)]
pub struct Options {
    /// Lower `import numpy` (the scalar subset, which the interpreted guest provides
    /// too: `guest-sdk/src/numpy.py`).
    pub numpy: bool,
    /// Most iterations of one unrolled `for` loop.
    pub max_unroll: usize,
    /// Most IR statements of one function after inlining and unrolling.
    pub max_stmts: usize,
    /// Put a proved fast path in front of a predicate's costly rest where it depends
    /// on one float ([`stpr_ir::guard`]): the same verdicts, less work a point.
    pub fast_paths: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            numpy: true,
            max_unroll: 256,
            max_stmts: 20_000,
            fast_paths: true,
        }
    }
}

const MAX_INLINE_DEPTH: usize = 16;

#[derive(Clone, Debug)]
enum Bind<'a> {
    Val(Value<'a>),
    /// Bound where the Bool `flag` holds: reading it elsewhere is an UnboundLocalError.
    Maybe(Expr, Value<'a>),
    /// Bound on some paths only, joined where no flag is kept (a loop exit): refused.
    Unknown,
    /// Different types on different paths.
    Conflict,
}

/// Where a `return` goes: out of the function, or (inlined helper) into a result slot.
struct Inline {
    block_depth: usize,
    result: Option<Value<'static>>,
    name: String,
}

/// The lowering of one function body (the predicate's, the bounding box's, or a
/// module-level assignment's), with helpers and lambdas inlined into it.
pub(crate) struct FnLowering<'a, 'g> {
    g: &'g Globals<'a>,
    src: &'g Src,
    pub opts: &'g Options,
    pub locals: Vec<Ty>,
    pub out: Vec<IStmt>,
    env: HashMap<String, Bind<'a>>,
    /// Names assigned somewhere in the current function body (Python's local scope).
    local_names: HashSet<String>,
    /// The path cannot reach the next statement (it returned or raised).
    done: bool,
    blocks: usize,
    inline: Vec<Inline>,
    stmts_emitted: usize,
    /// Enclosing unrolled loops of the current function that use break/continue.
    loops: Vec<LoopCx<'a>>,
    pub line: u32,
    /// The current scope (function activation, comprehension, lambda) and the ones
    /// around it, innermost last: what lambdas and exception handlers read names from.
    scope_id: u32,
    next_scope: u32,
    outer: Vec<Scope<'a>>,
    /// Names of the current (lambda) scope read from an enclosing function: unbound
    /// there is a NameError, not an UnboundLocalError.
    free: HashSet<String>,
    /// Names of the function read inside a list comprehension: an unbound read there
    /// is a NameError in Python 3.11 (the comprehension is a function of its own) but
    /// an UnboundLocalError from 3.12 on (PEP 709 inlines it), and RustPython, the
    /// interpreted tier, does the latter. Such a read is refused.
    comp_split: HashSet<String>,
    /// Enclosing `try` statements, innermost last (across inlined helpers).
    tries: Vec<TryCx<'a>>,
    /// A refusal found where the caller cannot return one (inside `check`).
    deferred: Option<NotCompiled>,
}

/// An unrolled loop with `break` (a block around all iterations) or `continue` (a
/// block around each iteration).
struct LoopCx<'a> {
    /// `blocks` outside the loop's block and outside the current iteration's block.
    brk_depth: usize,
    cont_depth: usize,
    /// Names the loop may rebind: they get slots where exits join.
    names: Vec<String>,
    brk: Landing<'a>,
    cont: Landing<'a>,
}

/// The names at the end of a block, joined over the exits that jump there: every path
/// stores the loop's names into the same slots (as helper results do).
#[derive(Default)]
struct Landing<'a> {
    paths: usize,
    /// The environment of the first path (names the loop does not bind are the same on
    /// every path).
    base: HashMap<String, Bind<'a>>,
    names: HashMap<String, Bind<'a>>,
    /// Names that held the same literal on every path so far: they stay constants (a
    /// `while` condition over them still folds).
    constants: HashMap<String, Scalar>,
}

pub(crate) fn lower_predicate<'a>(
    def: &'a ast::StmtFunctionDef,
    g: &Globals<'a>,
    src: &Src,
    opts: &Options,
) -> LowerResult<Func> {
    let mut fx = FnLowering::new(g, src, opts, def);
    let params = simple_params(def, &fx)?;
    if params.len() != 3 {
        return fx.refuse(format!(
            "the predicate takes {} parameters, not (x, y, z)",
            params.len()
        ));
    }
    for (i, p) in params.iter().enumerate() {
        fx.locals.push(Ty::F64);
        fx.env.insert(
            p.clone(),
            Bind::Val(Value::Scalar(Scalar::new(
                PyTy::Float,
                Expr::Local(i as Slot),
            ))),
        );
    }
    fx.body(&def.body)?;
    fx.deferred()?;
    if !fx.done {
        fx.emit(IStmt::Return(Ret::NotBool));
    }
    Ok(Func {
        params: 3,
        locals: fx.locals,
        body: fx.out,
    })
}

pub(crate) fn lower_bbox<'a>(
    def: &'a ast::StmtFunctionDef,
    g: &Globals<'a>,
    src: &Src,
    opts: &Options,
) -> LowerResult<Func> {
    let mut fx = FnLowering::new(g, src, opts, def);
    let params = simple_params(def, &fx)?;
    if !params.is_empty() {
        return fx.refuse("the bounding-box function takes parameters".into());
    }
    fx.inline.push(Inline {
        block_depth: usize::MAX,
        result: None,
        name: "<bbox>".into(),
    });
    fx.body(&def.body)?;
    fx.deferred()?;
    if !fx.done {
        fx.emit(IStmt::Return(Ret::Raise(ErrKind::BadBox)));
    }
    Ok(Func {
        params: 0,
        locals: fx.locals,
        body: fx.out,
    })
}

/// A module-level assignment: the value is computed now, with the IR evaluator.
pub(crate) fn module_assign<'a>(
    stmt: &'a Stmt,
    g: &mut Globals<'a>,
    src: &Src,
    opts: &Options,
) -> LowerResult<()> {
    let gs = g.clone();
    let mut fx = FnLowering {
        line: src.line(stmt.range().start().to_usize()),
        ..FnLowering::bare(&gs, src, opts)
    };
    // Module scope: every name is global; the "locals" of this pass are the globals.
    for (k, v) in &gs {
        fx.env.insert(k.clone(), Bind::Val(v.clone()));
    }
    fx.local_names = gs.keys().cloned().collect();
    collect_assigned(std::slice::from_ref(stmt), &mut fx.local_names);
    fx.stmt(stmt)?;
    fx.deferred()?;
    let mut results = Vec::new();
    let names: Vec<String> = fx.env.keys().cloned().collect();
    for n in &names {
        if let Some(Bind::Val(v)) = fx.env.get(n) {
            collect_exprs(v, &mut results);
        }
    }
    let vals = stpr_ir::eval_values(&fx.locals, &fx.out, &results).map_err(|k| NotCompiled {
        reason: format!("the module raises when it runs ({})", k.message()),
        line: fx.line,
    })?;
    let mut it = vals.into_iter();
    for n in names {
        match fx.env.remove(&n) {
            Some(Bind::Val(v)) => {
                g.insert(n, substitute(v, &mut it));
            }
            _ => return fx.refuse(format!("module-level name {n} is not a constant")),
        }
    }
    Ok(())
}

fn collect_exprs(v: &Value, out: &mut Vec<Expr>) {
    match v {
        Value::Scalar(s) => {
            out.push(s.e.clone());
            out.push(s.cplx.clone().unwrap_or(Expr::B(false)));
        }
        Value::Tuple(items) | Value::List(items) => {
            items.iter().for_each(|i| collect_exprs(i, out))
        }
        Value::Array(items) => items.iter().for_each(|s| {
            out.push(s.e.clone());
            out.push(Expr::B(false));
        }),
        _ => {}
    }
}

fn substitute<'a>(v: Value<'a>, it: &mut impl Iterator<Item = stpr_ir::Val>) -> Value<'a> {
    let lit = |val: Option<stpr_ir::Val>| match val {
        Some(stpr_ir::Val::F(f)) => Expr::F(f),
        Some(stpr_ir::Val::I(i)) => Expr::I(i),
        Some(stpr_ir::Val::B(b)) => Expr::B(b),
        None => Expr::F(f64::NAN),
    };
    match v {
        Value::Scalar(s) => {
            let e = lit(it.next());
            let c = lit(it.next());
            let mut n = Scalar { e, ..s.clone() };
            n.nonneg = s.nonneg || Scalar::new(s.ty, n.e.clone()).nonneg;
            n.cplx = if c == Expr::B(true) {
                Some(Expr::B(true))
            } else {
                None
            };
            Value::Scalar(n)
        }
        Value::Tuple(items) => Value::Tuple(items.into_iter().map(|i| substitute(i, it)).collect()),
        Value::List(items) => Value::List(items.into_iter().map(|i| substitute(i, it)).collect()),
        Value::Array(items) => Value::Array(
            items
                .into_iter()
                .map(|s| {
                    let e = lit(it.next());
                    it.next();
                    Scalar { e, ..s }
                })
                .collect(),
        ),
        other => other,
    }
}

fn simple_params(def: &ast::StmtFunctionDef, fx: &FnLowering) -> LowerResult<Vec<String>> {
    let p = &def.parameters;
    if p.vararg.is_some() || p.kwarg.is_some() || !p.kwonlyargs.is_empty() {
        return fx.refuse(format!(
            "function {} has *args, **kwargs or keyword-only parameters",
            def.name.id.as_str()
        ));
    }
    Ok(p.posonlyargs
        .iter()
        .chain(p.args.iter())
        .map(|a| a.parameter.name.id.as_str().to_owned())
        .collect())
}

/// The names an assignment target binds.
fn collect_targets(e: &ast::Expr, out: &mut HashSet<String>) {
    match e {
        ast::Expr::Name(n) => {
            out.insert(n.id.as_str().to_owned());
        }
        ast::Expr::Tuple(t) => t.elts.iter().for_each(|e| collect_targets(e, out)),
        ast::Expr::List(t) => t.elts.iter().for_each(|e| collect_targets(e, out)),
        ast::Expr::Starred(s) => collect_targets(&s.value, out),
        _ => {}
    }
}

/// Names bound anywhere in `body` (not inside nested defs): Python's local names.
fn collect_assigned(body: &[Stmt], out: &mut HashSet<String>) {
    let target = collect_targets;
    for s in body {
        match s {
            Stmt::Assign(a) => a.targets.iter().for_each(|t| target(t, out)),
            Stmt::AugAssign(a) => target(&a.target, out),
            Stmt::AnnAssign(a) => target(&a.target, out),
            Stmt::For(f) => {
                target(&f.target, out);
                collect_assigned(&f.body, out);
                collect_assigned(&f.orelse, out);
            }
            Stmt::While(w) => {
                collect_assigned(&w.body, out);
                collect_assigned(&w.orelse, out);
            }
            Stmt::If(i) => {
                collect_assigned(&i.body, out);
                for c in &i.elif_else_clauses {
                    collect_assigned(&c.body, out);
                }
            }
            Stmt::Try(t) => {
                collect_assigned(&t.body, out);
                for ast::ExceptHandler::ExceptHandler(h) in &t.handlers {
                    if let Some(n) = &h.name {
                        out.insert(n.id.as_str().to_owned());
                    }
                    collect_assigned(&h.body, out);
                }
                collect_assigned(&t.orelse, out);
                collect_assigned(&t.finalbody, out);
            }
            Stmt::FunctionDef(d) => {
                out.insert(d.name.id.as_str().to_owned());
            }
            Stmt::Import(i) => i.names.iter().for_each(|a| {
                let n = a.asname.as_ref().unwrap_or(&a.name).id.as_str();
                out.insert(n.split('.').next().unwrap_or(n).to_owned());
            }),
            Stmt::ImportFrom(i) => i.names.iter().for_each(|a| {
                out.insert(a.asname.as_ref().unwrap_or(&a.name).id.as_str().to_owned());
            }),
            _ => {}
        }
    }
}

impl<'a> Landing<'a> {
    fn env(self) -> HashMap<String, Bind<'a>> {
        let mut env = self.base;
        for (n, b) in self.names {
            let b = match (b, self.constants.get(&n)) {
                (Bind::Val(Value::Scalar(_)), Some(k)) => Bind::Val(Value::Scalar(k.clone())),
                (b, _) => b,
            };
            env.insert(n, b);
        }
        env
    }
}

impl<'a, 'g> FnLowering<'a, 'g> {
    fn bare(g: &'g Globals<'a>, src: &'g Src, opts: &'g Options) -> Self {
        FnLowering {
            g,
            src,
            opts,
            locals: Vec::new(),
            out: Vec::new(),
            env: HashMap::new(),
            local_names: HashSet::new(),
            done: false,
            blocks: 0,
            inline: Vec::new(),
            stmts_emitted: 0,
            loops: Vec::new(),
            line: 0,
            scope_id: 0,
            next_scope: 0,
            outer: Vec::new(),
            free: HashSet::new(),
            comp_split: HashSet::new(),
            tries: Vec::new(),
            deferred: None,
        }
    }

    fn new(
        g: &'g Globals<'a>,
        src: &'g Src,
        opts: &'g Options,
        def: &'a ast::StmtFunctionDef,
    ) -> Self {
        let mut fx = FnLowering::bare(g, src, opts);
        // Scope 0 is the module's.
        fx.scope_id = 1;
        fx.next_scope = 1;
        fx.line = src.line(def.range.start().to_usize());
        collect_assigned(&def.body, &mut fx.local_names);
        for p in def
            .parameters
            .args
            .iter()
            .chain(def.parameters.posonlyargs.iter())
        {
            fx.local_names
                .insert(p.parameter.name.id.as_str().to_owned());
        }
        fx
    }

    pub fn refuse<T>(&self, reason: String) -> LowerResult<T> {
        Err(NotCompiled {
            reason,
            line: self.line,
        })
    }

    fn at(&mut self, node: &impl Ranged) {
        self.line = self.src.line(node.range().start().to_usize());
    }

    pub fn emit(&mut self, s: IStmt) {
        self.stmts_emitted += 1;
        self.out.push(s);
    }

    pub fn slot(&mut self, ty: Ty) -> LowerResult<Slot> {
        if self.locals.len() >= 4000 {
            return self.refuse("more than 4000 locals after inlining".into());
        }
        self.locals.push(ty);
        Ok((self.locals.len() - 1) as Slot)
    }

    /// Folds constant trees and puts anything bigger than a leaf in a fresh slot.
    pub fn val(&mut self, ty: PyTy, e: Expr) -> LowerResult<Scalar> {
        let e = fold(e);
        if matches!(e, Expr::F(_) | Expr::I(_) | Expr::B(_) | Expr::Local(_)) {
            return Ok(Scalar::new(ty, e));
        }
        let s = self.slot(ty.ir())?;
        self.emit(IStmt::Set(s, e));
        Ok(Scalar::new(ty, Expr::Local(s)))
    }

    /// Python raises `kind` where `cond` holds.
    pub fn check(&mut self, cond: Expr, kind: ErrKind) {
        self.check_cls(cond, kind, ExceptionClass::of(kind));
    }

    /// Same, with the Python class where `kind` alone does not say it.
    fn check_cls(&mut self, cond: Expr, kind: ErrKind, cls: ExceptionClass) {
        let cond = fold(cond);
        if cond != Expr::B(false) {
            let then = self.raise_stmts(kind, cls);
            self.emit(IStmt::If(cond, then, vec![]));
        }
    }

    /// The operation always raises here (a NameError, a TypeError Python would find).
    /// The path goes on as dead code with a placeholder value.
    pub fn raise_now(&mut self, kind: ErrKind) -> Value<'a> {
        self.raise_cls(kind, ExceptionClass::of(kind))
    }

    fn raise_cls(&mut self, kind: ErrKind, cls: ExceptionClass) -> Value<'a> {
        self.check_cls(Expr::B(true), kind, cls);
        Value::Dead
    }

    fn deferred(&mut self) -> LowerResult<()> {
        match self.deferred.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Lowers statements into a separate list (a branch), returning it and whether the
    /// branch cannot fall through.
    fn branch(
        &mut self,
        f: impl FnOnce(&mut Self) -> LowerResult<()>,
    ) -> LowerResult<(Vec<IStmt>, bool)> {
        let saved = std::mem::take(&mut self.out);
        let saved_done = std::mem::replace(&mut self.done, false);
        let r = f(self);
        let body = std::mem::replace(&mut self.out, saved);
        let done = std::mem::replace(&mut self.done, saved_done);
        r?;
        Ok((body, done))
    }
}

/// A helper's result has no borrowed parts (its shape was built from slots).
fn relabel<'a>(v: Value<'static>) -> Value<'a> {
    match v {
        Value::Scalar(s) => Value::Scalar(s),
        Value::Tuple(items) => Value::Tuple(items.into_iter().map(relabel).collect()),
        Value::List(items) => Value::List(items.into_iter().map(relabel).collect()),
        Value::Array(a) => Value::Array(a),
        Value::None => Value::None,
        Value::Module(m) => Value::Module(m),
        Value::Builtin(b) => Value::Builtin(b),
        Value::Unsupported(u) => Value::Unsupported(u),
        Value::Str(t) => Value::Str(t),
        Value::Lambda(_) => Value::None,
        Value::User(_) => Value::None,
        Value::Dead => Value::Dead,
    }
}
