//! stpr-lower: lowers an LLM-written predicate module (the ruff AST that RustPython's
//! parser produces, so both tiers see the same program) to [`stpr_ir::Module`], or
//! says why it cannot: [`NotCompiled`] with a reason and a line. A predicate that is
//! refused keeps running on RustPython; nothing is ever approximated.
//!
//! The lowering is an abstract interpretation of the module: names map to compile-time
//! values ([`value::Value`]): IR scalars with their Python type, tuples, numpy arrays,
//! modules and functions. Helpers are inlined, `for` loops over static sequences
//! unrolled, module constants folded with the IR's own evaluator.

mod builtins;
mod func;
mod value;

use std::collections::HashMap;

use ruff_python_ast::{self as ast, Stmt};
use ruff_text_size::Ranged;

pub use func::Options;
use value::Value;

/// Why a module stays on the interpreted tier.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NotCompiled {
    pub reason: String,
    /// 1-based source line of the construct, 0 when it is about the whole module.
    pub line: u32,
}

impl std::fmt::Display for NotCompiled {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "not compiled (line {}): {}", self.line, self.reason)
    }
}
impl std::error::Error for NotCompiled {}

pub(crate) type LowerResult<T> = Result<T, NotCompiled>;

/// The guest/host contract, whose name prefixes the lowering shares.
#[allow(dead_code)]
mod abi {
    include!("../../guest-sdk/src/abi.rs");
}
pub use abi::{BBOX_PREFIX, PREDICATE_PREFIX};

/// Lowers `source`, selecting `is_in_constraints_<object>` (or the only predicate when
/// `object` is empty), with the guest's rules for choosing.
pub fn lower_source(source: &str, object: &str, opts: &Options) -> LowerResult<stpr_ir::Module> {
    let parsed = ruff_python_parser::parse_module(source).map_err(|e| NotCompiled {
        reason: format!("syntax error: {}", e.error),
        line: 0,
    })?;
    lower_module(parsed.syntax(), source, object, opts)
}

/// Same as [`lower_source`] for an already parsed module (the guest parses once).
pub fn lower_module(
    m: &ast::ModModule,
    source: &str,
    object: &str,
    opts: &Options,
) -> LowerResult<stpr_ir::Module> {
    let src = Src::new(source);
    let globals = module_globals(&m.body, &src, opts)?;
    let (pred_name, pred) = pick_predicate(&globals, object)?;
    let obj = pred_name[PREDICATE_PREFIX.len()..].to_owned();
    let predicate = func::lower_predicate(pred, &globals, &src, opts)?;
    let bbox_name = format!("{BBOX_PREFIX}{obj}");
    let bbox = match globals.get(&bbox_name) {
        Some(Value::User(def)) => Some(func::lower_bbox(def, &globals, &src, opts)?),
        _ => None,
    };
    let mut module = stpr_ir::Module {
        object: obj,
        predicate,
        bbox,
    };
    let limits = stpr_ir::Limits::default();
    stpr_ir::validate(&module, &limits).map_err(|e| NotCompiled {
        reason: format!("the lowered IR is too large or invalid: {e}"),
        line: 0,
    })?;
    if opts.fast_paths {
        let plain = module.predicate.clone();
        // A fast path that takes the module past a limit is not worth refusing it for.
        if stpr_ir::guard::add_fast_path(&mut module.predicate).is_some()
            && stpr_ir::validate(&module, &limits).is_err()
        {
            module.predicate = plain;
        }
    }
    Ok(module)
}

fn pick_predicate<'a>(
    g: &Globals<'a>,
    object: &str,
) -> LowerResult<(String, &'a ast::StmtFunctionDef)> {
    let mut preds: Vec<(&String, &'a ast::StmtFunctionDef)> = g
        .iter()
        .filter_map(|(k, v)| match v {
            Value::User(d) if k.starts_with(PREDICATE_PREFIX) => Some((k, *d)),
            _ => None,
        })
        .collect();
    preds.sort_by(|a, b| a.0.cmp(b.0));
    let fail = |reason: String| Err(NotCompiled { reason, line: 0 });
    if object.is_empty() {
        match preds.len() {
            1 => Ok((preds[0].0.clone(), preds[0].1)),
            0 => fail(format!(
                "no function named {PREDICATE_PREFIX}<object>(x, y, z) is defined"
            )),
            _ => fail("several predicate functions are defined; name the object".into()),
        }
    } else {
        let want = format!("{PREDICATE_PREFIX}{object}");
        match preds.iter().find(|p| *p.0 == want) {
            Some(p) => Ok((want, p.1)),
            None => fail(format!("no function named {want}(x, y, z) is defined")),
        }
    }
}

/// Module-level names after the module ran: what the predicate's globals are.
pub(crate) type Globals<'a> = HashMap<String, Value<'a>>;

/// Runs the module body at compile time. Only effect-free statements are allowed:
/// imports of allowed modules, function definitions, constant assignments, docstrings,
/// `pass`, and an `if __name__ == "__main__":` block (which never runs in the guest).
fn module_globals<'a>(body: &'a [Stmt], src: &Src, opts: &Options) -> LowerResult<Globals<'a>> {
    let mut g: Globals<'a> = HashMap::new();
    for stmt in body {
        let line = src.line(stmt.range().start().to_usize());
        let refuse = |what: &str| {
            Err(NotCompiled {
                reason: what.to_owned(),
                line,
            })
        };
        match stmt {
            Stmt::Import(_) | Stmt::ImportFrom(_) => {
                for (name, v) in builtins::import(stmt, opts, line)? {
                    g.insert(name, v);
                }
            }
            Stmt::FunctionDef(def) => {
                if !def.decorator_list.is_empty() || def.is_async {
                    return refuse("decorated or async function");
                }
                g.insert(def.name.id.as_str().to_owned(), Value::User(def));
            }
            Stmt::Assign(_) | Stmt::AnnAssign(_) | Stmt::AugAssign(_) => {
                func::module_assign(stmt, &mut g, src, opts)?;
            }
            Stmt::Expr(e) if matches!(*e.value, ast::Expr::StringLiteral(_)) => {}
            // The interpreter printed it once at load; it cannot change a verdict.
            Stmt::Expr(e) if constant_print(&e.value, &g) => {}
            Stmt::Pass(_) => {}
            Stmt::If(s) if is_main_guard(&s.test) => {}
            _ => {
                return refuse(
                    "a module-level statement other than imports, defs and constant assignments",
                )
            }
        }
    }
    Ok(g)
}

/// `print(...)` of literals and module constants, with literal keyword arguments.
fn constant_print(e: &ast::Expr, g: &Globals) -> bool {
    fn lit(e: &ast::Expr, g: &Globals) -> bool {
        match e {
            ast::Expr::StringLiteral(_)
            | ast::Expr::NumberLiteral(_)
            | ast::Expr::BooleanLiteral(_)
            | ast::Expr::NoneLiteral(_) => true,
            ast::Expr::UnaryOp(u) => matches!(*u.operand, ast::Expr::NumberLiteral(_)),
            ast::Expr::Tuple(t) => t.elts.iter().all(|e| lit(e, g)),
            ast::Expr::Name(n) => {
                matches!(
                    g.get(n.id.as_str()),
                    Some(Value::Scalar(s)) if matches!(s.e, stpr_ir::Expr::F(_) | stpr_ir::Expr::I(_) | stpr_ir::Expr::B(_))
                ) || matches!(g.get(n.id.as_str()), Some(Value::Str(_) | Value::None))
            }
            _ => false,
        }
    }
    let ast::Expr::Call(c) = e else {
        return false;
    };
    let is_print = matches!(&*c.func, ast::Expr::Name(n) if n.id.as_str() == "print")
        && !g.contains_key("print");
    is_print
        && c.arguments.args.iter().all(|a| lit(a, g))
        && c.arguments.keywords.iter().all(|k| {
            matches!(
                k.arg.as_ref().map(|a| a.id.as_str()),
                Some("sep" | "end" | "flush")
            ) && lit(&k.value, g)
        })
}

fn is_main_guard(test: &ast::Expr) -> bool {
    let ast::Expr::Compare(c) = test else {
        return false;
    };
    let name = matches!(&*c.left, ast::Expr::Name(n) if n.id.as_str() == "__name__");
    let main = matches!(c.comparators.first(), Some(ast::Expr::StringLiteral(s)) if s.value.to_str() == "__main__");
    name && main && c.ops.len() == 1 && c.ops[0] == ast::CmpOp::Eq
}

/// Byte offset to line number.
pub(crate) struct Src {
    starts: Vec<usize>,
}

impl Src {
    fn new(text: &str) -> Src {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Src { starts }
    }
    pub(crate) fn line(&self, offset: usize) -> u32 {
        match self.starts.binary_search(&offset) {
            Ok(i) => i as u32 + 1,
            Err(i) => i as u32,
        }
    }
}
