//! RustPython's compiler folds `constant OP constant` by rules of its own, and some of
//! them are not Python's: `6.0 // 2.0` folds to 0.0 (any exact float floor division
//! does), `-0.147 // 5e-324` to -0.0 instead of -inf, `10 ** -30` loses its last bits.
//! CPython folds with its run-time operations, so a folded value is the one the
//! program would compute anyway. Here each maximal constant arithmetic expression is
//! computed first, by the interpreter's run-time operations (which follow CPython, see
//! `cpython.rs`), and written back into the source as its value: the compiler then
//! finds nothing of that kind left to fold. An expression that raises, or whose value
//! is not an int, a float or a bool, is left as written: the compiler folds none of
//! those, and it raises when it runs, as in CPython.

use malachite_bigint::BigInt;
use num_traits::{Num, ToPrimitive};
use ruff_python_ast::{self as ast, visitor, Expr, Number, Operator, UnaryOp};
use ruff_text_size::{Ranged, TextRange};
use rustpython_vm::{
    builtins::{PyFloat, PyInt},
    AsObject, PyObjectRef, VirtualMachine,
};

/// Ints larger than this are left to the compiler, whose exact int folds are right and
/// bound their own cost (a fold here must not run a huge power at load).
const MAX_FOLD_BITS: u64 = 4096;

/// `src` with its constant arithmetic replaced by the values CPython computes; `None`
/// when there is none, or `src` does not parse (the compiler reports that).
pub(crate) fn fold_constants(vm: &VirtualMachine, src: &str) -> Option<String> {
    let parsed = ruff_python_parser::parse_module(src).ok()?;
    let mut finder = Folds {
        vm,
        found: Vec::new(),
    };
    visitor::Visitor::visit_body(&mut finder, &parsed.syntax().body);
    if finder.found.is_empty() {
        return None;
    }
    // The visitor takes some parts out of source order (a comprehension's loops first).
    finder.found.sort_by_key(|(range, _)| range.start());
    let mut out = String::with_capacity(src.len());
    let mut at = 0usize;
    for (range, text) in finder.found {
        let (start, end) = (range.start().to_usize(), range.end().to_usize());
        out.push_str(&src[at..start]);
        // Parentheses keep the precedence; the newlines keep every later line's number.
        out.push('(');
        out.push_str(&text);
        for _ in src[start..end].matches('\n') {
            out.push('\n');
        }
        out.push(')');
        at = end;
    }
    out.push_str(&src[at..]);
    Some(out)
}

struct Folds<'v> {
    vm: &'v VirtualMachine,
    /// Source ranges in order, each with the literal that replaces it.
    found: Vec<(TextRange, String)>,
}

impl<'a> visitor::Visitor<'a> for Folds<'_> {
    fn visit_expr(&mut self, expr: &'a Expr) {
        if let Expr::BinOp(_) = expr {
            if let Some(text) = self.value(expr).and_then(|v| literal(self.vm, &v)) {
                self.found.push((expr.range(), text));
                return;
            }
        }
        visitor::walk_expr(self, expr);
    }

    // An annotation may be kept as text (`from __future__ import annotations`).
    fn visit_annotation(&mut self, _expr: &'a Expr) {}
}

impl Folds<'_> {
    /// The value of a constant arithmetic expression, by the interpreter's operations.
    fn value(&self, e: &Expr) -> Option<PyObjectRef> {
        let vm = self.vm;
        let v = match e {
            Expr::NumberLiteral(n) => match &n.value {
                Number::Float(f) => vm.ctx.new_float(*f).into(),
                Number::Int(i) => vm.ctx.new_int(int_value(i)?).into(),
                Number::Complex { .. } => return None,
            },
            Expr::BooleanLiteral(b) => vm.ctx.new_bool(b.value).into(),
            Expr::UnaryOp(u) => {
                let a = self.value(&u.operand)?;
                small(&a)?;
                match u.op {
                    UnaryOp::USub => vm._neg(&a),
                    UnaryOp::UAdd => vm._pos(&a),
                    UnaryOp::Invert => vm._invert(&a),
                    UnaryOp::Not => return None,
                }
                .ok()?
            }
            Expr::BinOp(b) => {
                let (l, r) = (self.value(&b.left)?, self.value(&b.right)?);
                small(&l)?;
                small(&r)?;
                let (l, r) = (&*l, &*r);
                match b.op {
                    Operator::Add => vm._add(l, r),
                    Operator::Sub => vm._sub(l, r),
                    Operator::Mult => vm._mul(l, r),
                    Operator::Div => vm._truediv(l, r),
                    Operator::FloorDiv => vm._floordiv(l, r),
                    Operator::Mod => vm._mod(l, r),
                    Operator::Pow => {
                        // An int power's size is the base's bits times the exponent.
                        if let (Some(base), Some(exp)) = (int_bits(l), int_of(r)) {
                            let exp = u64::try_from(exp).unwrap_or(0);
                            if base.saturating_mul(exp) > MAX_FOLD_BITS {
                                return None;
                            }
                        }
                        vm._pow(l, r, vm.ctx.none.as_object())
                    }
                    Operator::LShift => {
                        if int_of(r).is_none_or(|s| s > MAX_FOLD_BITS as i64) {
                            return None;
                        }
                        vm._lshift(l, r)
                    }
                    Operator::RShift => vm._rshift(l, r),
                    Operator::BitAnd => vm._and(l, r),
                    Operator::BitOr => vm._or(l, r),
                    Operator::BitXor => vm._xor(l, r),
                    Operator::MatMult => return None,
                }
                .ok()?
            }
            _ => return None,
        };
        Some(v)
    }
}

/// An int literal's value (the parser keeps a big one as its token).
fn int_value(i: &ast::Int) -> Option<BigInt> {
    let text: String = i.to_string().chars().filter(|c| *c != '_').collect();
    let lower = text.to_ascii_lowercase();
    let (digits, radix) = match lower.get(..2) {
        Some("0x") => (&lower[2..], 16),
        Some("0o") => (&lower[2..], 8),
        Some("0b") => (&lower[2..], 2),
        _ => (lower.as_str(), 10),
    };
    BigInt::from_str_radix(digits, radix).ok()
}

fn int_bits(o: &rustpython_vm::PyObject) -> Option<u64> {
    o.downcast_ref::<PyInt>().map(|i| i.as_bigint().bits())
}

fn int_of(o: &rustpython_vm::PyObject) -> Option<i64> {
    o.downcast_ref::<PyInt>()
        .and_then(|i| i.as_bigint().to_i64())
}

/// `Some` unless `o` is an int too large to fold here.
fn small(o: &PyObjectRef) -> Option<()> {
    int_bits(o).is_none_or(|b| b <= MAX_FOLD_BITS).then_some(())
}

/// Source text that the compiler reads back as exactly `v` (`None`: not an int, float
/// or bool, or a value with no such text).
fn literal(vm: &VirtualMachine, v: &PyObjectRef) -> Option<String> {
    if v.class().is(vm.ctx.types.bool_type) {
        return Some(
            if v.is(&vm.ctx.true_value) {
                "True"
            } else {
                "False"
            }
            .to_owned(),
        );
    }
    if let Some(i) = v.downcast_ref::<PyInt>() {
        if v.class().is(vm.ctx.types.int_type) {
            return Some(i.as_bigint().to_string());
        }
        return None;
    }
    let f = v.downcast_ref::<PyFloat>()?.to_f64();
    if !v.class().is(vm.ctx.types.float_type) {
        return None;
    }
    Some(if f.is_nan() {
        // No literal is a NaN; the compiler folds inf - inf to one (NaNs are canonical).
        "1e999 - 1e999".to_owned()
    } else if f.is_infinite() {
        if f > 0.0 { "1e999" } else { "-1e999" }.to_owned()
    } else {
        // Rust's shortest round-trip text, with an exponent or a point so it stays a float.
        let s = format!("{f:?}");
        if s.contains(['.', 'e', 'E']) {
            s
        } else {
            format!("{s}.0")
        }
    })
}
