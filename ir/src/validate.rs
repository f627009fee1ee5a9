//! Checks a module as untrusted input: decoded IR may come from anywhere (a cache, a
//! guest), so nothing downstream (evaluator, codegen) may rely on anything not checked
//! here: sizes, nesting, slot indices and types.

use crate::{Expr, Func, Module, Ret, Stmt, Ty};

/// Caps on what a valid module may contain.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    pub max_locals: usize,
    pub max_nodes: usize,
    pub max_depth: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_locals: 4096,
            max_nodes: 200_000,
            max_depth: 64,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ValidateError {
    pub func: &'static str,
    pub what: String,
}

impl std::fmt::Display for ValidateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "invalid IR in the {} function: {}", self.func, self.what)
    }
}
impl std::error::Error for ValidateError {}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Predicate,
    BBox,
}

struct Checker<'a> {
    func: &'a Func,
    kind: Kind,
    limits: Limits,
    nodes: usize,
    name: &'static str,
}

pub fn validate(m: &Module, limits: &Limits) -> Result<(), ValidateError> {
    if m.object.len() > 256 {
        return Err(ValidateError {
            func: "module",
            what: "object name longer than 256 bytes".into(),
        });
    }
    check_func(&m.predicate, Kind::Predicate, limits)?;
    if let Some(b) = &m.bbox {
        check_func(b, Kind::BBox, limits)?;
    }
    Ok(())
}

fn check_func(func: &Func, kind: Kind, limits: &Limits) -> Result<(), ValidateError> {
    let name = if kind == Kind::Predicate {
        "predicate"
    } else {
        "bounding-box"
    };
    let mut c = Checker {
        func,
        kind,
        limits: *limits,
        nodes: 0,
        name,
    };
    let want_params = if kind == Kind::Predicate { 3 } else { 0 };
    if func.params != want_params {
        return c.err(format!(
            "has {} parameters, expected {want_params}",
            func.params
        ));
    }
    if func.locals.len() > limits.max_locals {
        return c.err(format!(
            "{} locals, more than {}",
            func.locals.len(),
            limits.max_locals
        ));
    }
    if func.locals.len() < func.params as usize
        || func.locals[..func.params as usize]
            .iter()
            .any(|t| *t != Ty::F64)
    {
        return c.err("parameters must be F64 locals".into());
    }
    c.stmts(&func.body, 0, 0)
}

impl Checker<'_> {
    fn err<T>(&self, what: String) -> Result<T, ValidateError> {
        Err(ValidateError {
            func: self.name,
            what,
        })
    }

    fn count(&mut self, depth: usize) -> Result<(), ValidateError> {
        self.nodes += 1;
        if self.nodes > self.limits.max_nodes {
            return self.err(format!("more than {} nodes", self.limits.max_nodes));
        }
        if depth > self.limits.max_depth {
            return self.err(format!("nested deeper than {}", self.limits.max_depth));
        }
        Ok(())
    }

    fn slot(&self, s: u16) -> Result<Ty, ValidateError> {
        match self.func.locals.get(s as usize) {
            Some(t) => Ok(*t),
            None => self.err(format!(
                "slot {s} out of range ({} locals)",
                self.func.locals.len()
            )),
        }
    }

    fn stmts(&mut self, body: &[Stmt], depth: usize, blocks: u32) -> Result<(), ValidateError> {
        for s in body {
            self.count(depth)?;
            match s {
                Stmt::Set(slot, e) => {
                    let want = self.slot(*slot)?;
                    if (*slot as usize) < self.func.params as usize {
                        return self.err(format!("assignment to parameter slot {slot}"));
                    }
                    self.expect(e, want, depth + 1)?;
                }
                Stmt::If(c, a, b) => {
                    self.expect(c, Ty::Bool, depth + 1)?;
                    self.stmts(a, depth + 1, blocks)?;
                    self.stmts(b, depth + 1, blocks)?;
                }
                Stmt::Block(b) => self.stmts(b, depth + 1, blocks + 1)?,
                Stmt::Exit(n) => {
                    if *n >= blocks {
                        return self.err(format!("exit {n} with only {blocks} enclosing blocks"));
                    }
                }
                Stmt::Return(r) => self.ret(r, depth + 1)?,
            }
        }
        Ok(())
    }

    fn ret(&mut self, r: &Ret, depth: usize) -> Result<(), ValidateError> {
        match (r, self.kind) {
            (Ret::Value(es), Kind::Predicate) if es.len() == 1 => {
                self.expect(&es[0], Ty::Bool, depth)
            }
            (Ret::Value(es), Kind::BBox) if es.len() == 6 => {
                es.iter().try_for_each(|e| self.expect(e, Ty::F64, depth))
            }
            (Ret::Value(es), _) => self.err(format!("returns {} values", es.len())),
            (Ret::NotBool, Kind::BBox) => self.err("a bounding box cannot return NotBool".into()),
            _ => Ok(()),
        }
    }

    fn expect(&mut self, e: &Expr, want: Ty, depth: usize) -> Result<(), ValidateError> {
        let got = self.expr(e, depth)?;
        if got != want {
            return self.err(format!("expected {want:?}, found {got:?} in {}", short(e)));
        }
        Ok(())
    }

    fn expr(&mut self, e: &Expr, depth: usize) -> Result<Ty, ValidateError> {
        self.count(depth)?;
        Ok(match e {
            Expr::F(_) => Ty::F64,
            Expr::I(_) => Ty::I64,
            Expr::B(_) => Ty::Bool,
            Expr::Local(s) => self.slot(*s)?,
            Expr::Un(op, a) => {
                let (arg, res) = op.signature();
                self.expect(a, arg, depth + 1)?;
                res
            }
            Expr::Bin(op, a, b) => {
                let (arg, res) = op.signature();
                self.expect(a, arg, depth + 1)?;
                self.expect(b, arg, depth + 1)?;
                res
            }
            Expr::Call(fun, args) => {
                let (params, res) = fun.signature();
                if params.len() != args.len() {
                    return self.err(format!(
                        "{fun:?} takes {} arguments, given {}",
                        params.len(),
                        args.len()
                    ));
                }
                for (a, t) in args.iter().zip(params) {
                    self.expect(a, *t, depth + 1)?;
                }
                res
            }
            Expr::Select(c, a, b) => {
                self.expect(c, Ty::Bool, depth + 1)?;
                let t = self.expr(a, depth + 1)?;
                self.expect(b, t, depth + 1)?;
                t
            }
        })
    }
}

fn short(e: &Expr) -> String {
    let s = format!("{e:?}");
    if s.len() > 60 {
        let mut cut = 60;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        format!("{}...", &s[..cut])
    } else {
        s
    }
}
