//! Function bodies: statements, expressions and Python's operator semantics.

use std::collections::{HashMap, HashSet};

use ruff_python_ast::{self as ast, CmpOp, Operator, Stmt};
use ruff_text_size::Ranged;
use stpr_ir::{BinOp, ErrKind, Expr, Fun, Func, Ret, Slot, Stmt as IStmt, Ty, UnOp};

use crate::value::{Lv, PyTy, Scalar};
use crate::{builtins, Globals, NotCompiled, Src, R};

mod comp;
mod flow;

use flow::{Cls, Scope, TryCx};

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
const TWO53: f64 = 9_007_199_254_740_992.0;

#[derive(Clone, Debug)]
enum Bind<'a> {
    Val(Lv<'a>),
    /// Bound where the Bool `flag` holds: reading it elsewhere is an UnboundLocalError.
    Maybe(Expr, Lv<'a>),
    /// Bound on some paths only, joined where no flag is kept (a loop exit): refused.
    Unknown,
    /// Different types on different paths.
    Conflict,
}

/// Where a `return` goes: out of the function, or (inlined helper) into a result slot.
struct Inline {
    block_depth: usize,
    result: Option<Lv<'static>>,
    name: String,
}

pub(crate) struct Fx<'a, 'g> {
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
    konst: HashMap<String, Scalar>,
}

pub(crate) fn lower_predicate<'a>(
    def: &'a ast::StmtFunctionDef,
    g: &Globals<'a>,
    src: &Src,
    opts: &Options,
) -> R<Func> {
    let mut fx = Fx::new(g, src, opts, def);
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
            Bind::Val(Lv::S(Scalar::new(PyTy::Float, Expr::Local(i as Slot)))),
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
) -> R<Func> {
    let mut fx = Fx::new(g, src, opts, def);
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
) -> R<()> {
    let gs = g.clone();
    let mut fx = Fx {
        line: src.line(stmt.range().start().to_usize()),
        ..Fx::bare(&gs, src, opts)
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

fn collect_exprs(v: &Lv, out: &mut Vec<Expr>) {
    match v {
        Lv::S(s) => {
            out.push(s.e.clone());
            out.push(s.cplx.clone().unwrap_or(Expr::B(false)));
        }
        Lv::Tuple(items) | Lv::List(items) => items.iter().for_each(|i| collect_exprs(i, out)),
        Lv::Array(items) => items.iter().for_each(|s| {
            out.push(s.e.clone());
            out.push(Expr::B(false));
        }),
        _ => {}
    }
}

fn substitute<'a>(v: Lv<'a>, it: &mut impl Iterator<Item = stpr_ir::Val>) -> Lv<'a> {
    let lit = |val: Option<stpr_ir::Val>| match val {
        Some(stpr_ir::Val::F(f)) => Expr::F(f),
        Some(stpr_ir::Val::I(i)) => Expr::I(i),
        Some(stpr_ir::Val::B(b)) => Expr::B(b),
        None => Expr::F(f64::NAN),
    };
    match v {
        Lv::S(s) => {
            let e = lit(it.next());
            let c = lit(it.next());
            let mut n = Scalar { e, ..s.clone() };
            n.nonneg = s.nonneg || Scalar::new(s.ty, n.e.clone()).nonneg;
            n.cplx = if c == Expr::B(true) {
                Some(Expr::B(true))
            } else {
                None
            };
            Lv::S(n)
        }
        Lv::Tuple(items) => Lv::Tuple(items.into_iter().map(|i| substitute(i, it)).collect()),
        Lv::List(items) => Lv::List(items.into_iter().map(|i| substitute(i, it)).collect()),
        Lv::Array(items) => Lv::Array(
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

fn simple_params(def: &ast::StmtFunctionDef, fx: &Fx) -> R<Vec<String>> {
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
/// Could this value be a NaN float object (anything but a non-NaN float constant)?
fn may_be_nan(v: &Lv) -> bool {
    match v {
        Lv::S(s) => s.ty.is_float() && !matches!(s.e, Expr::F(f) if !f.is_nan()),
        _ => false,
    }
}

fn slotable(v: &Lv) -> bool {
    match v {
        Lv::S(s) => s.cplx.is_none(),
        Lv::Tuple(items) | Lv::List(items) => items.iter().all(slotable),
        Lv::Array(_) | Lv::None => true,
        _ => false,
    }
}

impl<'a> Landing<'a> {
    fn env(self) -> HashMap<String, Bind<'a>> {
        let mut env = self.base;
        for (n, b) in self.names {
            let b = match (b, self.konst.get(&n)) {
                (Bind::Val(Lv::S(_)), Some(k)) => Bind::Val(Lv::S(k.clone())),
                (b, _) => b,
            };
            env.insert(n, b);
        }
        env
    }
}

impl<'a, 'g> Fx<'a, 'g> {
    fn bare(g: &'g Globals<'a>, src: &'g Src, opts: &'g Options) -> Self {
        Fx {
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
        let mut fx = Fx::bare(g, src, opts);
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

    pub fn refuse<T>(&self, reason: String) -> R<T> {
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

    pub fn slot(&mut self, ty: Ty) -> R<Slot> {
        if self.locals.len() >= 4000 {
            return self.refuse("more than 4000 locals after inlining".into());
        }
        self.locals.push(ty);
        Ok((self.locals.len() - 1) as Slot)
    }

    /// Folds constant trees and puts anything bigger than a leaf in a fresh slot.
    pub fn val(&mut self, ty: PyTy, e: Expr) -> R<Scalar> {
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
        self.check_cls(cond, kind, Cls::of(kind));
    }

    /// Same, with the Python class where `kind` alone does not say it.
    fn check_cls(&mut self, cond: Expr, kind: ErrKind, cls: Cls) {
        let cond = fold(cond);
        if cond != Expr::B(false) {
            let then = self.raise_stmts(kind, cls);
            self.emit(IStmt::If(cond, then, vec![]));
        }
    }

    /// The operation always raises here (a NameError, a TypeError Python would find).
    /// The path goes on as dead code with a placeholder value.
    pub fn raise_now(&mut self, kind: ErrKind) -> Lv<'a> {
        self.raise_cls(kind, Cls::of(kind))
    }

    fn raise_cls(&mut self, kind: ErrKind, cls: Cls) -> Lv<'a> {
        self.check_cls(Expr::B(true), kind, cls);
        Lv::Dead
    }

    fn deferred(&mut self) -> R<()> {
        match self.deferred.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Lowers statements into a separate list (a branch), returning it and whether the
    /// branch cannot fall through.
    fn branch(&mut self, f: impl FnOnce(&mut Self) -> R<()>) -> R<(Vec<IStmt>, bool)> {
        let saved = std::mem::take(&mut self.out);
        let saved_done = std::mem::replace(&mut self.done, false);
        let r = f(self);
        let body = std::mem::replace(&mut self.out, saved);
        let done = std::mem::replace(&mut self.done, saved_done);
        r?;
        Ok((body, done))
    }

    // ---------------------------------------------------------------- statements

    fn body(&mut self, stmts: &'a [Stmt]) -> R<()> {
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

    fn stmt(&mut self, s: &'a Stmt) -> R<()> {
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
                if matches!(cur, Lv::List(_)) {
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
                if cls != Cls::Unknown {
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
                        then.extend(self.raise_stmts(ErrKind::Explicit, Cls::Assertion));
                        self.emit(IStmt::If(fails, then, vec![]));
                    }
                    _ => self.check_cls(fails, ErrKind::Explicit, Cls::Assertion),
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
    fn exc_args(&mut self, args: impl IntoIterator<Item = &'a ast::Expr>) -> R<()> {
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

    fn ret(&mut self, value: Option<&'a ast::Expr>) -> R<()> {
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
    fn return_expr(&mut self, e: &'a ast::Expr) -> R<()> {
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

    fn return_rest(&mut self, rest: &RestBoolOp<'a>) -> R<()> {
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

    fn return_value(&mut self, v: &Lv<'a>) -> R<()> {
        let r = match v {
            Lv::S(s) if s.ty == PyTy::Bool => Ret::Value(vec![s.e.clone()]),
            _ => Ret::NotBool,
        };
        self.emit(IStmt::Return(r));
        self.done = true;
        Ok(())
    }

    fn bbox_return(&mut self, value: Option<&'a ast::Expr>) -> R<()> {
        let v = match value {
            Some(e) => self.expr(e)?,
            None => Lv::None,
        };
        let items = match v {
            Lv::Tuple(items) | Lv::List(items) if items.len() == 6 => items,
            _ => {
                self.emit(IStmt::Return(Ret::Raise(ErrKind::BadBox)));
                self.done = true;
                return Ok(());
            }
        };
        let mut out = Vec::new();
        for it in items {
            match it {
                Lv::S(s) if s.cplx.is_none() && s.ty == PyTy::Int => {
                    out.push(Expr::Un(UnOp::IToF, Box::new(s.e)))
                }
                Lv::S(s) if s.cplx.is_none() && s.ty.is_float() => out.push(s.e),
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
    fn helper_return(&mut self, value: Option<&'a ast::Expr>) -> R<()> {
        let v = match value {
            Some(e) => self.expr(e)?,
            None => Lv::None,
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
    fn fresh_like(&mut self, v: &Lv<'a>) -> R<Lv<'static>> {
        Ok(match v {
            Lv::S(s) => {
                if s.cplx.is_some() {
                    return self.refuse("a possibly complex value flows out of a helper".into());
                }
                let slot = self.slot(s.ty.ir())?;
                Lv::S(Scalar {
                    nonneg: s.nonneg,
                    ..Scalar::new(s.ty, Expr::Local(slot))
                })
            }
            Lv::Tuple(items) => {
                Lv::Tuple(items.iter().map(|i| self.fresh_like(i)).collect::<R<_>>()?)
            }
            Lv::List(items) => {
                Lv::List(items.iter().map(|i| self.fresh_like(i)).collect::<R<_>>()?)
            }
            Lv::Array(items) => {
                let mut out = Vec::new();
                for s in items {
                    let slot = self.slot(s.ty.ir())?;
                    out.push(Scalar::new(s.ty, Expr::Local(slot)));
                }
                Lv::Array(out)
            }
            Lv::None => Lv::None,
            _ => return self.refuse(format!("a helper returns a {}", v.kind())),
        })
    }

    /// Emits `dst = v` slot by slot; false when the shapes or types differ.
    fn store_into(&mut self, dst: &Lv<'_>, v: &Lv<'a>) -> R<bool> {
        match (dst, v) {
            (Lv::S(d), Lv::S(s)) if d.ty == s.ty && s.cplx.is_none() => {
                if let Expr::Local(slot) = d.e {
                    self.emit(IStmt::Set(slot, s.e.clone()));
                }
                Ok(true)
            }
            (Lv::Tuple(d), Lv::Tuple(s)) | (Lv::List(d), Lv::List(s)) if d.len() == s.len() => {
                for (a, b) in d.iter().zip(s) {
                    if !self.store_into(a, b)? {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            (Lv::Array(d), Lv::Array(s)) if d.len() == s.len() => {
                for (a, b) in d.iter().zip(s) {
                    if !self.store_into(&Lv::S(a.clone()), &Lv::S(b.clone()))? {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            (Lv::None, Lv::None) => Ok(true),
            _ => Ok(false),
        }
    }

    fn assign(&mut self, target: &'a ast::Expr, v: Lv<'a>) -> R<()> {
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
                    Lv::Tuple(items) | Lv::List(items) => items,
                    Lv::Array(items) => items.into_iter().map(Lv::S).collect(),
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
    ) -> R<()> {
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
    ) -> R<HashMap<String, Bind<'a>>> {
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

    fn join(
        &mut self,
        x: &Lv<'a>,
        xo: &mut Vec<IStmt>,
        y: &Lv<'a>,
        yo: &mut Vec<IStmt>,
    ) -> R<Bind<'a>> {
        Ok(match (x, y) {
            // A path whose value always raised never gets here at run time.
            (Lv::Dead, v) | (v, Lv::Dead) => Bind::Val(v.clone()),
            (Lv::S(p), Lv::S(q)) if p.ty == q.ty && p.cplx.is_none() && q.cplx.is_none() => {
                // `same`: the derived `==` says `0.0 == -0.0`, and their signs show.
                if p.e.same(&q.e) {
                    Bind::Val(x.clone())
                } else {
                    let s = self.slot(p.ty.ir())?;
                    xo.push(IStmt::Set(s, p.e.clone()));
                    yo.push(IStmt::Set(s, q.e.clone()));
                    Bind::Val(Lv::S(Scalar {
                        nonneg: p.nonneg && q.nonneg,
                        ..Scalar::new(p.ty, Expr::Local(s))
                    }))
                }
            }
            (Lv::Tuple(p), Lv::Tuple(q)) | (Lv::List(p), Lv::List(q)) if p.len() == q.len() => {
                let mut items = Vec::new();
                for (a, b) in p.iter().zip(q) {
                    match self.join(a, xo, b, yo)? {
                        Bind::Val(v) => items.push(v),
                        other => return Ok(other),
                    }
                }
                Bind::Val(if matches!(x, Lv::List(_)) {
                    Lv::List(items)
                } else {
                    Lv::Tuple(items)
                })
            }
            (Lv::None, Lv::None) => Bind::Val(Lv::None),
            (Lv::Module(p), Lv::Module(q)) if p == q => Bind::Val(x.clone()),
            (Lv::Builtin(p), Lv::Builtin(q)) if p == q => Bind::Val(x.clone()),
            (Lv::User(p), Lv::User(q)) if std::ptr::eq(*p, *q) => Bind::Val(x.clone()),
            (Lv::Str(p), Lv::Str(q)) if p == q => Bind::Val(x.clone()),
            (Lv::Lambda(p), Lv::Lambda(q)) if std::rc::Rc::ptr_eq(p, q) => Bind::Val(x.clone()),
            _ => Bind::Conflict,
        })
    }

    fn for_loop(&mut self, f: &'a ast::StmtFor) -> R<()> {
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
        let mut next = |fx: &mut Self| -> R<bool> {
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
        next: &mut dyn FnMut(&mut Self) -> R<bool>,
    ) -> R<()> {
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
        next: &mut dyn FnMut(&mut Self) -> R<bool>,
        has_brk: bool,
        has_cont: bool,
    ) -> R<()> {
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
    fn land(&mut self, brk: bool) -> R<()> {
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
    fn land_env(
        &mut self,
        mut l: Landing<'a>,
        names: &[String],
        env: &HashMap<String, Bind<'a>>,
    ) -> R<Landing<'a>> {
        if l.paths == 0 {
            l.base = env.clone();
        }
        for n in names {
            let cur = env.get(n).cloned();
            let lit = match &cur {
                Some(Bind::Val(Lv::S(s)))
                    if s.cplx.is_none() && matches!(s.e, Expr::F(_) | Expr::I(_) | Expr::B(_)) =>
                {
                    Some(s.clone())
                }
                _ => None,
            };
            match lit {
                // Compared as bits: -0.0 and 0.0 differ, NaN is itself.
                Some(s) if l.paths == 0 => {
                    l.konst.insert(n.clone(), s);
                }
                Some(s)
                    if l.konst
                        .get(n)
                        .is_some_and(|k| k.ty == s.ty && k.e.same(&s.e)) => {}
                _ => {
                    l.konst.remove(n);
                }
            }
            let new = if l.paths == 0 {
                match cur {
                    // An expression that always raised: this path never gets here at
                    // run time, a later path gives the shape.
                    Some(Bind::Val(Lv::Dead)) => Some(Bind::Val(Lv::Dead)),
                    Some(Bind::Val(v)) => Some(self.land_first(&v)?),
                    other => other,
                }
            } else {
                match (l.names.get(n), cur) {
                    (None, None) => None,
                    (Some(Bind::Conflict), _) | (_, Some(Bind::Conflict)) => Some(Bind::Conflict),
                    (Some(Bind::Val(d)), Some(Bind::Val(Lv::Dead))) => Some(Bind::Val(d.clone())),
                    (Some(Bind::Val(Lv::Dead)), Some(Bind::Val(v))) => Some(self.land_first(&v)?),
                    (Some(Bind::Val(d)), Some(Bind::Val(v))) => {
                        let d = d.clone();
                        Some(if self.land_more(&d, &v)? {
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

    /// The first path to a landing: numbers get slots; modules and functions stay.
    fn land_first(&mut self, v: &Lv<'a>) -> R<Bind<'a>> {
        if matches!(
            v,
            Lv::Module(_)
                | Lv::Builtin(_)
                | Lv::User(_)
                | Lv::Unsupported(_)
                | Lv::Str(_)
                | Lv::Lambda(_)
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

    fn land_more(&mut self, d: &Lv<'a>, v: &Lv<'a>) -> R<bool> {
        Ok(match (d, v) {
            (Lv::Module(p), Lv::Module(q)) => p == q,
            (Lv::Builtin(p), Lv::Builtin(q)) => p == q,
            (Lv::User(p), Lv::User(q)) => std::ptr::eq(*p, *q),
            (Lv::Unsupported(p), Lv::Unsupported(q)) => p == q,
            (Lv::Str(p), Lv::Str(q)) => p == q,
            (Lv::Lambda(p), Lv::Lambda(q)) => std::rc::Rc::ptr_eq(p, q),
            (
                Lv::Module(_)
                | Lv::Builtin(_)
                | Lv::User(_)
                | Lv::Unsupported(_)
                | Lv::Str(_)
                | Lv::Lambda(_),
                _,
            ) => false,
            _ => self.store_into(d, v)?,
        })
    }

    /// The values a `for` iterates over, all known now: literal tuples and lists (or
    /// names bound to them), numpy arrays, `range` with constant arguments, and
    /// `enumerate`/`zip` of those.
    fn iteration_items(&mut self, it: &'a ast::Expr) -> R<Vec<Lv<'a>>> {
        if let ast::Expr::Call(c) = it {
            if let ast::Expr::Name(n) = &*c.func {
                let name = n.id.as_str();
                if matches!(self.lookup_global(name), Some(Lv::Builtin(_)) | None)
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
                                    Lv::Tuple(vec![
                                        Lv::S(Scalar::new(PyTy::Int, Expr::I(i as i64))),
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
                                .map(|i| Lv::Tuple(lists.iter().map(|l| l[i].clone()).collect()))
                                .collect());
                        }
                        _ => {}
                    }
                }
            }
        }
        match self.expr(it)? {
            Lv::Tuple(items) | Lv::List(items) => Ok(items),
            Lv::Dead => Ok(Vec::new()),
            Lv::Array(items) => Ok(items.into_iter().map(Lv::S).collect()),
            other => self.refuse(format!(
                "a for loop over a {} (only literal sequences and constant ranges)",
                other.kind()
            )),
        }
    }

    fn range_items(&mut self, c: &'a ast::ExprCall) -> R<Vec<Lv<'a>>> {
        let mut args = Vec::new();
        for a in c.arguments.args.iter() {
            match self.expr(a)? {
                Lv::S(s) if s.konst_i().is_some() => args.push(s.konst_i().unwrap_or(0)),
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
            out.push(Lv::S(Scalar::new(PyTy::Int, Expr::I(i))));
            i = match i.checked_add(step) {
                Some(v) => v,
                None => break,
            };
        }
        Ok(out)
    }

    // --------------------------------------------------------------- expressions

    fn lookup_global(&self, name: &str) -> Option<Lv<'a>> {
        self.g
            .get(name)
            .cloned()
            .or_else(|| builtins::builtin(name))
    }

    fn name(&mut self, n: &str) -> R<Lv<'a>> {
        if self.local_names.contains(n) {
            // A free name of a lambda, unbound in its function, is a NameError.
            let unbound = if self.free.contains(n) {
                Cls::Name
            } else {
                Cls::Unbound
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
            None => Ok(self.raise_cls(ErrKind::Explicit, Cls::Name)),
        }
    }

    pub fn expr(&mut self, e: &'a ast::Expr) -> R<Lv<'a>> {
        match e {
            ast::Expr::NumberLiteral(n) => match &n.value {
                ast::Number::Int(i) => match i.as_i64() {
                    Some(v) => Ok(Lv::S(Scalar::new(PyTy::Int, Expr::I(v)))),
                    None => self.refuse("an int literal beyond 64 bits".into()),
                },
                ast::Number::Float(f) => Ok(Lv::S(Scalar::new(PyTy::Float, Expr::F(*f)))),
                ast::Number::Complex { .. } => self.refuse("complex literal".into()),
            },
            ast::Expr::BooleanLiteral(b) => Ok(Lv::S(Scalar::new(PyTy::Bool, Expr::B(b.value)))),
            ast::Expr::NoneLiteral(_) => Ok(Lv::None),
            ast::Expr::Name(n) => self.name(n.id.as_str()),
            ast::Expr::Tuple(t) => Ok(Lv::Tuple(
                t.elts.iter().map(|e| self.expr(e)).collect::<R<_>>()?,
            )),
            ast::Expr::List(t) => Ok(Lv::List(
                t.elts.iter().map(|e| self.expr(e)).collect::<R<_>>()?,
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
                    return Ok(Lv::S(Scalar::new(
                        PyTy::Bool,
                        fold(Expr::Un(UnOp::Not, Box::new(c))),
                    )));
                }
                let v = self.expr(&u.operand)?;
                self.unary(u.op, v)
            }
            ast::Expr::Compare(c) => {
                let b = self.compare(c)?;
                Ok(Lv::S(b))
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
            ast::Expr::StringLiteral(s) => Ok(Lv::Str(s.value.to_str().to_owned())),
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
    fn branch_value(&mut self, e: &'a ast::Expr) -> R<(Vec<IStmt>, Lv<'a>)> {
        let mut v = None;
        let (stmts, _) = self.branch(|fx| {
            v = Some(fx.expr(e)?);
            Ok(())
        })?;
        Ok((stmts, v.unwrap_or(Lv::None)))
    }

    fn subscript(&mut self, base: Lv<'a>, idx: Lv<'a>) -> R<Lv<'a>> {
        if matches!(base, Lv::Dead) || matches!(idx, Lv::Dead) {
            return Ok(Lv::Dead);
        }
        let Lv::S(i) = &idx else {
            return self.refuse("a subscript that is not an int".into());
        };
        let Some(k) = i.konst_i() else {
            return self.refuse("a subscript that is not a constant int".into());
        };
        let items: Vec<Lv<'a>> = match base {
            Lv::Tuple(items) | Lv::List(items) => items,
            Lv::Array(items) => items.into_iter().map(Lv::S).collect(),
            other => return self.refuse(format!("subscript of a {}", other.kind())),
        };
        let n = items.len() as i64;
        let j = if k < 0 { k + n } else { k };
        if j < 0 || j >= n {
            return Ok(self.raise_cls(ErrKind::Value, Cls::Index));
        }
        Ok(items[j as usize].clone())
    }

    /// Truthiness of a value, as an IR Bool (`if`, `not`, `and`/`or` tests).
    pub fn truth(&mut self, v: &Lv<'a>) -> R<Expr> {
        Ok(match v {
            Lv::S(s) => {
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
            Lv::None | Lv::Dead => Expr::B(false),
            Lv::Tuple(items) | Lv::List(items) => Expr::B(!items.is_empty()),
            Lv::Str(t) => Expr::B(!t.is_empty()),
            Lv::Array(_) => {
                return self.refuse("truth value of a numpy array (ambiguous in numpy)".into())
            }
            _ => Expr::B(true),
        })
    }

    /// A condition: truthiness, with `and`/`or`/`not` short-circuiting.
    pub fn cond(&mut self, e: &'a ast::Expr) -> R<Expr> {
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
    fn lazy(&mut self, acc: Expr, and: bool, next: impl FnOnce(&mut Self) -> R<Expr>) -> R<Expr> {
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
    fn boolop_value(&mut self, b: &'a ast::ExprBoolOp) -> R<Lv<'a>> {
        let and = b.op == ast::BoolOp::And;
        let mut acc = self.expr(&b.values[0])?;
        for v in &b.values[1..] {
            let Lv::S(a) = acc.clone() else {
                return self.refuse("and/or over non-numbers".into());
            };
            let t = self.truth(&acc)?;
            let (mut stmts, nv) = self.branch_value(v)?;
            let Lv::S(n) = nv else {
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
            acc = Lv::S(Scalar {
                nonneg: a.nonneg && n.nonneg,
                ..Scalar::new(a.ty, Expr::Local(slot))
            });
        }
        Ok(acc)
    }

    fn compare(&mut self, c: &'a ast::ExprCompare) -> R<Scalar> {
        let mut left = self.expr(&c.left)?;
        let mut acc: Option<Expr> = None;
        let mut ty = PyTy::Bool;
        for (op, right_e) in c.ops.iter().zip(c.comparators.iter()) {
            let l = left.clone();
            let step = |fx: &mut Self| -> R<(Expr, Lv<'a>, PyTy)> {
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
                    let (r, t) = out.unwrap_or((Lv::None, PyTy::Bool));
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
    pub fn cmp(&mut self, op: CmpOp, l: &Lv<'a>, r: &Lv<'a>) -> R<(Expr, PyTy)> {
        match op {
            CmpOp::Is | CmpOp::IsNot => {
                let same = match (l, r) {
                    (Lv::None, Lv::None) => true,
                    (Lv::None, Lv::S(_)) | (Lv::S(_), Lv::None) => false,
                    _ => return self.refuse("`is` between values other than None".into()),
                };
                return Ok((Expr::B(same == (op == CmpOp::Is)), PyTy::Bool));
            }
            CmpOp::In | CmpOp::NotIn if matches!(r, Lv::Str(_)) => {
                return self.str_cmp(op, l, r);
            }
            CmpOp::In | CmpOp::NotIn => {
                let (Lv::Tuple(items) | Lv::List(items)) = r else {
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
        if matches!(l, Lv::Dead) || matches!(r, Lv::Dead) {
            return Ok((Expr::B(false), PyTy::Bool));
        }
        let eq = matches!(op, CmpOp::Eq | CmpOp::NotEq);
        if matches!(l, Lv::Str(_)) || matches!(r, Lv::Str(_)) {
            return self.str_cmp(op, l, r);
        }
        let (a, b) = match (l, r) {
            (Lv::S(a), Lv::S(b)) => (a, b),
            (Lv::None, _) | (_, Lv::None) if eq => {
                let same = matches!((l, r), (Lv::None, Lv::None));
                return Ok((Expr::B(same == (op == CmpOp::Eq)), PyTy::Bool));
            }
            (Lv::None, _) | (_, Lv::None) => {
                return Ok((self.raise_bool(ErrKind::Type), PyTy::Bool))
            }
            // A list never equals a tuple; ordering them is a TypeError.
            (Lv::Tuple(_), Lv::List(_)) | (Lv::List(_), Lv::Tuple(_)) if eq => {
                return Ok((Expr::B(op == CmpOp::NotEq), PyTy::Bool));
            }
            (Lv::Tuple(_), Lv::List(_)) | (Lv::List(_), Lv::Tuple(_)) => {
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
            if let Some(k) = i.konst_i() {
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

    fn unary(&mut self, op: ast::UnaryOp, v: Lv<'a>) -> R<Lv<'a>> {
        if let Lv::Dead = v {
            return Ok(Lv::Dead);
        }
        let Lv::S(s) = v else {
            if let Lv::Array(items) = v {
                if op == ast::UnaryOp::USub {
                    let mut out = Vec::new();
                    for s in items {
                        out.push(self.val(s.ty, Expr::Un(UnOp::FNeg, Box::new(s.e)))?);
                    }
                    return Ok(Lv::Array(out));
                }
            }
            return Ok(self.raise_now(ErrKind::Type));
        };
        match op {
            ast::UnaryOp::UAdd if s.ty.is_float() || s.ty == PyTy::Int => Ok(Lv::S(s)),
            ast::UnaryOp::UAdd | ast::UnaryOp::USub if matches!(s.ty, PyTy::Int | PyTy::Bool) => {
                let i = as_int(&s);
                if op == ast::UnaryOp::UAdd {
                    return Ok(Lv::S(self.val(PyTy::Int, i)?));
                }
                self.check(
                    Expr::Bin(BinOp::IEq, Box::new(i.clone()), Box::new(Expr::I(i64::MIN))),
                    ErrKind::IntOverflow,
                );
                Ok(Lv::S(
                    self.val(PyTy::Int, Expr::Un(UnOp::INeg, Box::new(i)))?,
                ))
            }
            ast::UnaryOp::USub if s.ty.is_float() => {
                let mut r = self.val(s.ty, Expr::Un(UnOp::FNeg, Box::new(s.e)))?;
                r.cplx = s.cplx;
                Ok(Lv::S(r))
            }
            _ => self.refuse(format!("unary {} on a {}", op.as_str(), s.ty.name())),
        }
    }

    pub fn binop(&mut self, op: Operator, l: Lv<'a>, r: Lv<'a>) -> R<Lv<'a>> {
        match (l, r) {
            (Lv::Dead, _) | (_, Lv::Dead) => Ok(Lv::Dead),
            (Lv::S(a), Lv::S(b)) => Ok(Lv::S(self.scalar_binop(op, &a, &b)?)),
            (Lv::Array(a), Lv::Array(b)) if a.len() == b.len() => {
                let mut out = Vec::new();
                for (x, y) in a.iter().zip(&b) {
                    out.push(self.scalar_binop(op, x, y)?);
                }
                Ok(Lv::Array(out))
            }
            (Lv::Array(a), Lv::S(b)) => {
                let mut out = Vec::new();
                for x in &a {
                    out.push(self.scalar_binop(op, x, &to_np(&b))?);
                }
                Ok(Lv::Array(out))
            }
            (Lv::S(a), Lv::Array(b)) => {
                let mut out = Vec::new();
                for y in &b {
                    out.push(self.scalar_binop(op, &to_np(&a), y)?);
                }
                Ok(Lv::Array(out))
            }
            (Lv::Tuple(a), Lv::Tuple(b)) if op == Operator::Add => {
                Ok(Lv::Tuple(a.into_iter().chain(b).collect()))
            }
            (Lv::List(a), Lv::List(b)) if op == Operator::Add => {
                Ok(Lv::List(a.into_iter().chain(b).collect()))
            }
            // "can only concatenate tuple (not "list") to tuple", and the reverse.
            (Lv::Tuple(_), Lv::List(_)) | (Lv::List(_), Lv::Tuple(_)) if op == Operator::Add => {
                Ok(self.raise_now(ErrKind::Type))
            }
            (Lv::None, _) | (_, Lv::None) => Ok(self.raise_now(ErrKind::Type)),
            (l, r) => self.refuse(format!(
                "operator {} on a {} and a {}",
                op.as_str(),
                l.kind(),
                r.kind()
            )),
        }
    }

    pub fn scalar_binop(&mut self, op: Operator, a: &Scalar, b: &Scalar) -> R<Scalar> {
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

    fn bitwise(&mut self, op: Operator, a: &Scalar, b: &Scalar) -> R<Scalar> {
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
    pub fn as_float(&mut self, s: &Scalar) -> R<Scalar> {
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

    fn int_binop(&mut self, op: Operator, a: Expr, b: Expr) -> R<Scalar> {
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

    fn int_pow(&mut self, a: Expr, b: Expr) -> R<Scalar> {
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
    ) -> R<Scalar> {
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

    fn float_pow(&mut self, a: &Scalar, b: &Scalar, _oa: &Scalar, ob: &Scalar) -> R<Scalar> {
        if b.konst_f() == Some(0.0) {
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
            || b.konst_f()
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
        let even = b.konst_f().is_some_and(|v| v.is_finite() && v % 2.0 == 0.0);
        Ok(Scalar {
            nonneg: even || a.nonneg,
            cplx,
            ..r
        })
    }

    /// numpy float64 arithmetic: IEEE everywhere, no exceptions (inf/nan and a warning).
    fn np_binop(&mut self, op: Operator, a: &Scalar, b: &Scalar) -> R<Scalar> {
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
            Operator::Pow => b.konst_f().is_some_and(|v| v % 2.0 == 0.0),
            _ => false,
        };
        let mut s = self.val(PyTy::NpFloat, e)?;
        s.nonneg = nonneg;
        Ok(s)
    }

    // ---------------------------------------------------------------------- calls

    fn call(&mut self, f: Lv<'a>, c: &'a ast::ExprCall) -> R<Lv<'a>> {
        match f {
            Lv::User(def) => self.inline_call(def, c),
            Lv::Lambda(l) => self.lambda_call(l, c),
            Lv::Str(_) => Ok(self.raise_now(ErrKind::Type)),
            Lv::Builtin(name) => {
                if let Some(v) = self.comp_call(name, c)? {
                    return Ok(v);
                }
                let mut args = Vec::new();
                for a in c.arguments.args.iter() {
                    if matches!(a, ast::Expr::Starred(_)) {
                        return self.refuse("*args in a call".into());
                    }
                    if name == "float" {
                        if let ast::Expr::StringLiteral(s) = a {
                            return builtins::float_of_str(self, s.value.to_str());
                        }
                    }
                    args.push(self.expr(a)?);
                }
                let mut kw = Vec::new();
                for k in c.arguments.keywords.iter() {
                    let Some(n) = &k.arg else {
                        return self.refuse("**kwargs in a call".into());
                    };
                    let v = self.expr(&k.value)?;
                    kw.push((n.id.as_str().to_owned(), v));
                }
                // Library functions take numbers here; a string would need its value.
                if args
                    .iter()
                    .chain(kw.iter().map(|k| &k.1))
                    .any(|a| matches!(a, Lv::Str(_)))
                {
                    return self.refuse(format!("a string passed to {name}"));
                }
                builtins::call(self, name, args, kw)
            }
            Lv::Unsupported(n) => self.refuse(format!("{n} is outside the compiled subset")),
            Lv::S(_) | Lv::None | Lv::Tuple(_) | Lv::List(_) | Lv::Array(_) => {
                Ok(self.raise_now(ErrKind::Type))
            }
            Lv::Module(_) => Ok(self.raise_now(ErrKind::Type)),
            Lv::Dead => Ok(Lv::Dead),
        }
    }

    /// A call's positional then keyword arguments, evaluated in order and bound to
    /// `params`; `Err` holds the value of a call Python refuses with a TypeError (too
    /// many arguments, an unknown or repeated keyword).
    pub(super) fn bind_args(
        &mut self,
        params: &[String],
        c: &'a ast::ExprCall,
    ) -> R<Result<Vec<Option<Lv<'a>>>, Lv<'a>>> {
        let mut bound: Vec<Option<Lv<'a>>> = vec![None; params.len()];
        if c.arguments.args.len() > params.len() {
            return Ok(Err(self.raise_now(ErrKind::Type)));
        }
        for (i, a) in c.arguments.args.iter().enumerate() {
            if matches!(a, ast::Expr::Starred(_)) {
                return self.refuse("*args in a call".into());
            }
            bound[i] = Some(self.expr(a)?);
        }
        for k in c.arguments.keywords.iter() {
            let Some(n) = &k.arg else {
                return self.refuse("**kwargs in a call".into());
            };
            let v = self.expr(&k.value)?;
            match params.iter().position(|p| p == n.id.as_str()) {
                Some(i) if bound[i].is_none() => bound[i] = Some(v),
                _ => return Ok(Err(self.raise_now(ErrKind::Type))),
            }
        }
        Ok(Ok(bound))
    }

    fn inline_call(&mut self, def: &'a ast::StmtFunctionDef, c: &'a ast::ExprCall) -> R<Lv<'a>> {
        let name = def.name.id.as_str().to_owned();
        // Recursion is inlined like any call: it ends at compile time when the base
        // case's test folds (a constant depth); otherwise the depth limit refuses it.
        if self.inline.len() >= MAX_INLINE_DEPTH {
            if self.inline.iter().any(|i| i.name == name) {
                return self.refuse(format!(
                    "recursive call of {name} more than {MAX_INLINE_DEPTH} deep (its depth \
                     is not decided at compile time)"
                ));
            }
            return self.refuse("helpers nested more than 16 deep".into());
        }
        let params = simple_params(def, self)?;
        let mut bound = match self.bind_args(&params, c)? {
            Ok(b) => b,
            Err(type_error) => return Ok(type_error),
        };
        let all: Vec<&ast::ParameterWithDefault> = def
            .parameters
            .posonlyargs
            .iter()
            .chain(def.parameters.args.iter())
            .collect();
        for (i, p) in all.iter().enumerate() {
            if bound[i].is_none() {
                match &p.default {
                    Some(d) => bound[i] = Some(self.default_value(d)?),
                    None => return Ok(self.raise_now(ErrKind::Type)),
                }
            }
        }
        // The helper's own scope: its parameters and locals, the module's globals.
        self.push_scope();
        self.env.clear();
        self.local_names.clear();
        self.free.clear();
        // break/continue in the helper belong to its own loops.
        let saved_loops = std::mem::take(&mut self.loops);
        let saved_line = self.line;
        collect_assigned(&def.body, &mut self.local_names);
        for (p, v) in params.iter().zip(bound) {
            self.local_names.insert(p.clone());
            self.env.insert(p.clone(), Bind::Val(v.unwrap_or(Lv::None)));
        }
        self.inline.push(Inline {
            block_depth: self.blocks,
            result: None,
            name: name.clone(),
        });
        self.blocks += 1;
        let r = self.branch(|fx| {
            fx.body(&def.body)?;
            if !fx.done {
                fx.helper_return(None)?;
            }
            Ok(())
        });
        self.blocks -= 1;
        let inl = self.inline.pop();
        self.pop_scope();
        self.loops = saved_loops;
        self.line = saved_line;
        let (body, _) = r?;
        self.emit(IStmt::Block(body));
        let result = inl.and_then(|i| i.result).unwrap_or(Lv::None);
        Ok(relabel(result))
    }

    /// Defaults are evaluated where the def is, in module scope: only literals here.
    fn default_value(&mut self, d: &'a ast::Expr) -> R<Lv<'a>> {
        match d {
            ast::Expr::NumberLiteral(_)
            | ast::Expr::BooleanLiteral(_)
            | ast::Expr::NoneLiteral(_)
            | ast::Expr::UnaryOp(_) => self.expr(d),
            ast::Expr::Tuple(_) => self.expr(d),
            _ => self.refuse("a parameter default that is not a literal".into()),
        }
    }
}

/// A helper's result has no borrowed parts (its shape was built from slots).
fn relabel<'a>(v: Lv<'static>) -> Lv<'a> {
    match v {
        Lv::S(s) => Lv::S(s),
        Lv::Tuple(items) => Lv::Tuple(items.into_iter().map(relabel).collect()),
        Lv::List(items) => Lv::List(items.into_iter().map(relabel).collect()),
        Lv::Array(a) => Lv::Array(a),
        Lv::None => Lv::None,
        Lv::Module(m) => Lv::Module(m),
        Lv::Builtin(b) => Lv::Builtin(b),
        Lv::Unsupported(u) => Lv::Unsupported(u),
        Lv::Str(t) => Lv::Str(t),
        Lv::Lambda(_) => Lv::None,
        Lv::User(_) => Lv::None,
        Lv::Dead => Lv::Dead,
    }
}

/// A format spec that `format(v, spec)` accepts for a Python number (it cannot
/// raise): `[width][.precision][eEfFgG%]`, precision only with a float or a type code.
fn plain_format_spec(v: &Lv, spec: &str) -> bool {
    let Lv::S(s) = v else {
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

/// Evaluates an expression tree with no locals now (with the IR's own evaluator, so
/// folding can never disagree with run time).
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
