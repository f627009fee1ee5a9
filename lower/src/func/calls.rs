//! Calls: builtins and library functions, helpers inlined at each call (with their
//! arguments bound to parameters and defaults), lambdas.

use ruff_python_ast as ast;
use stpr_ir::{ErrKind, Stmt as IStmt};

use super::{collect_assigned, relabel, simple_params, Bind, FnLowering, Inline, MAX_INLINE_DEPTH};
use crate::value::Value;
use crate::{builtins, LowerResult};

impl<'a, 'g> FnLowering<'a, 'g> {
    pub(super) fn call(&mut self, f: Value<'a>, c: &'a ast::ExprCall) -> LowerResult<Value<'a>> {
        match f {
            Value::User(def) => self.inline_call(def, c),
            Value::Lambda(l) => self.lambda_call(l, c),
            Value::Str(_) => Ok(self.raise_now(ErrKind::Type)),
            Value::Builtin(name) => {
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
                    .any(|a| matches!(a, Value::Str(_)))
                {
                    return self.refuse(format!("a string passed to {name}"));
                }
                builtins::call(self, name, args, kw)
            }
            Value::Unsupported(n) => self.refuse(format!("{n} is outside the compiled subset")),
            Value::Scalar(_) | Value::None | Value::Tuple(_) | Value::List(_) | Value::Array(_) => {
                Ok(self.raise_now(ErrKind::Type))
            }
            Value::Module(_) => Ok(self.raise_now(ErrKind::Type)),
            Value::Dead => Ok(Value::Dead),
        }
    }

    /// A call's positional then keyword arguments, evaluated in order and bound to
    /// `params`; `Err` holds the value of a call Python refuses with a TypeError (too
    /// many arguments, an unknown or repeated keyword).
    pub(super) fn bind_args(
        &mut self,
        params: &[String],
        c: &'a ast::ExprCall,
    ) -> LowerResult<Result<Vec<Option<Value<'a>>>, Value<'a>>> {
        let mut bound: Vec<Option<Value<'a>>> = vec![None; params.len()];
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

    fn inline_call(
        &mut self,
        def: &'a ast::StmtFunctionDef,
        c: &'a ast::ExprCall,
    ) -> LowerResult<Value<'a>> {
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
            self.env
                .insert(p.clone(), Bind::Val(v.unwrap_or(Value::None)));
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
        let result = inl.and_then(|i| i.result).unwrap_or(Value::None);
        Ok(relabel(result))
    }

    /// Defaults are evaluated where the def is, in module scope: only literals here.
    fn default_value(&mut self, d: &'a ast::Expr) -> LowerResult<Value<'a>> {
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
