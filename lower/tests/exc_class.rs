//! The Python class of each exception: what a handler catches must be exactly what
//! CPython 3.11 raises (math.pow's ValueError vs OverflowError, float ** special cases,
//! free variables in comprehensions, exception arguments and assert messages that
//! raise, lists vs tuples, complex results).

mod common;

use common::*;

/// `try: v = <expr> ... except ValueError: 1 except OverflowError: 2 except
/// ZeroDivisionError: 3 except TypeError: 4`, the result as `v`-dependent verdicts:
/// returns which handler ran (0: none).
fn which(expr: &str, x: f64, y: f64) -> u8 {
    let src = pred(&format!(
        "    try:\n        v = {expr}\n    except ValueError:\n        return z == 1.0\n    \
         except OverflowError:\n        return z == 2.0\n    except ZeroDivisionError:\n        \
         return z == 3.0\n    except TypeError:\n        return z == 4.0\n    return z == 0.0\n"
    ));
    for k in 0..5u8 {
        if run(&src, x, y, k as f64) == T {
            return k;
        }
    }
    panic!("no handler verdict for {expr} at ({x}, {y})");
}

#[test]
fn math_pow_overflow_is_overflow_error() {
    assert_eq!(which("math.pow(x, y)", 10.0, 400.0), 2);
    assert_eq!(which("math.pow(x, y)", 0.0, -1.0), 1);
    assert_eq!(which("math.pow(x, y)", -8.0, 0.5), 1);
    assert_eq!(which("math.pow(x, y)", 0.0, f64::NEG_INFINITY), 0);
    assert_eq!(which("math.pow(x, y)", 1e-300, -400.0), 2);
    assert_eq!(which("math.pow(x, y)", 2.0, -1e6), 0);
}

#[test]
fn float_pow_special_cases_in_cpython_order() {
    assert_eq!(which("x ** y", 0.0, f64::NEG_INFINITY), 0);
    assert_eq!(which("x ** y", -0.0, f64::NEG_INFINITY), 0);
    assert_eq!(which("x ** y", 0.0, -2.0), 3);
    assert_eq!(which("x ** y", 10.0, 400.0), 2);
    assert_eq!(which("x ** y", f64::NAN, -1.0), 0);
    // A negative base to a fractional power overflowing: complex OverflowError.
    assert_eq!(which("x ** y", -1e300, 1.5), 2);
    assert_eq!(which("x ** y", -1e-300, -1.5), 2);
    assert_eq!(which("x ** y", -2.0, 1.5), 0);
    let src = pred("    p = max(x, 0.0) ** y\n    return p > 1.0\n");
    assert_eq!(run(&src, -1.0, f64::NEG_INFINITY, 0.0), T);
    assert_eq!(run(&src, 0.0, -1.0, 0.0), V::Raised(ErrKind::ZeroDivision));
}

#[test]
fn other_math_exception_classes() {
    assert_eq!(which("math.log(x, y)", 5.0, 1.0), 3);
    assert_eq!(which("math.log(x, y)", -5.0, 1.0), 1);
    assert_eq!(which("math.fmod(x, y)", 5.0, 0.0), 1);
    assert_eq!(which("math.sqrt(x) + math.acos(y)", 1.0, -2.0), 1);
    assert_eq!(which("math.exp(x)", 1000.0, 0.0), 2);
    assert_eq!(which("x % y", 5.0, 0.0), 3);
    assert_eq!(which("int(x) % int(y)", 5.0, 0.0), 3);
    assert_eq!(which("int(x)", f64::INFINITY, 0.0), 2);
    assert_eq!(which("int(x)", f64::NAN, 0.0), 1);
    assert_eq!(which("round(x)", f64::NEG_INFINITY, 0.0), 2);
    assert_eq!(which("math.floor(x)", f64::NAN, 0.0), 1);
    assert_eq!(which("0 ** -1 if x > 0 else 1.0", 1.0, 0.0), 3);
}

#[test]
fn floor_ceil_trunc_of_an_int_return_it() {
    // 2**60 + 1 has no float: math.floor of the int is exact.
    let src = pred(
        "    k = int(x) * 1152921504606846976 + 1\n    \
         return math.floor(k) == k and math.ceil(k) == k and math.trunc(k) == k and \
         math.floor(True) == 1\n",
    );
    assert_eq!(run(&src, 1.0, 0.0, 0.0), T);
    assert_eq!(run(&src, -3.0, 0.0, 0.0), T);
}

#[test]
fn complex_floor_division_is_a_type_error() {
    assert_eq!(which("(x ** 0.5) // y", -4.0, 0.0), 4);
    assert_eq!(which("(x ** 0.5) % y", -4.0, 2.0), 4);
    assert_eq!(which("(x ** 0.5) // y", 4.0, 0.0), 3);
    let r = refused(&pred("    return 1.0 / (x ** 0.5) > y\n"));
    assert!(r.contains("complex"), "{r}");
    let r = refused(&pred("    return (x ** 0.5) ** 2 > y\n"));
    assert!(r.contains("complex"), "{r}");
}

#[test]
fn comprehension_free_variable_is_a_name_error() {
    // In a list comprehension the class depends on the Python version (3.11
    // NameError, 3.12+ and RustPython UnboundLocalError): refused.
    let src = pred(
        "    if x > 0:\n        v = x\n    try:\n        r = [v + c for c in (y, z)][0] > 0\n    \
         except UnboundLocalError:\n        return True\n    return r\n",
    );
    let r = refused(&src);
    assert!(r.contains("list comprehension"), "{r}");
    // In a generator (not inlined in any version) it is a free variable: NameError.
    let comp = "any(v > c for c in (y, 1.0))";
    let src = pred(&format!(
        "    if x > 0:\n        v = x\n    try:\n        r = {comp}\n    \
         except UnboundLocalError:\n        return True\n    except NameError:\n        \
         return False\n    return r\n"
    ));
    assert_eq!(run(&src, -1.0, 0.0, 0.0), F);
    assert_eq!(run(&src, 5.0, 0.0, 0.0), T);
    // Read in the first iterable, in the function itself: UnboundLocalError.
    let src = pred(
        "    if x > 0:\n        w = x\n    try:\n        r = any(c > 0 for c in (w, y))\n    \
         except UnboundLocalError:\n        return True\n    return False\n",
    );
    assert_eq!(run(&src, -1.0, 0.0, 0.0), T);
}

#[test]
fn exception_arguments_and_assert_messages_are_evaluated() {
    let src = pred(
        "    try:\n        if x > 1.0:\n            raise ZeroDivisionError(math.log(y))\n        \
         return False\n    except ZeroDivisionError:\n        return True\n",
    );
    assert_eq!(run(&src, 2.0, 1.0, 0.0), T);
    assert_eq!(run(&src, 2.0, -1.0, 0.0), V::Raised(ErrKind::MathDomain));
    assert_eq!(run(&src, 0.0, -1.0, 0.0), F);
    let src = pred(
        "    try:\n        assert x < 2.0, math.sqrt(y)\n        return False\n    \
         except AssertionError:\n        return True\n",
    );
    assert_eq!(run(&src, 3.0, 4.0, 0.0), T);
    assert_eq!(run(&src, 3.0, -4.0, 0.0), V::Raised(ErrKind::MathDomain));
    // The message is only evaluated when the assertion fails.
    assert_eq!(run(&src, 1.0, -4.0, 0.0), F);
    // f-strings: the interpolated expressions run; a plain format spec cannot raise.
    let src = pred(
        "    try:\n        if x > 0:\n            raise ValueError(f\"{x:.2f} {1 / y}\")\n        \
         return False\n    except ValueError:\n        return True\n",
    );
    assert_eq!(run(&src, 1.0, 2.0, 0.0), T);
    assert_eq!(run(&src, 1.0, 0.0, 0.0), V::Raised(ErrKind::ZeroDivision));
    let r = refused(&pred(
        "    try:\n        raise ValueError(f\"{x:>{y}}\")\n    except ValueError:\n        \
         return True\n",
    ));
    assert!(r.contains("format spec"), "{r}");
    // Outside any try every exception is the same verdict: the message is not needed.
    let src = pred("    assert x < 2.0, f\"{x:+}\"\n    return True\n");
    assert_eq!(run(&src, 3.0, 0.0, 0.0), V::Raised(ErrKind::Explicit));
}

#[test]
fn lists_and_tuples_keep_their_type() {
    assert_eq!(which("(1.0, 2.0) + [x]", 0.0, 0.0), 4);
    assert_eq!(which("[x] + (1.0, 2.0)", 0.0, 0.0), 4);
    assert_eq!(which("[x] < (y,)", 0.0, 0.0), 4);
    assert_eq!(which("([x] + [y])[1] + ((x,) + (y,))[1]", 0.0, 0.0), 0);
    let src =
        pred("    return [x, y] == (x, y) or not ([x] != (x,)) or [v for v in (x,)] == (x,)\n");
    assert_eq!(run(&src, 1.0, 2.0, 0.0), F);
    let src = pred("    p = [x, y]\n    p += [z]\n    return len(p) == 3\n");
    assert!(refused(&src).contains("list"));
    let src = pred("    t = (x, y)\n    t += (z,)\n    return len(t) == 3\n");
    assert_eq!(run(&src, 1.0, 2.0, 3.0), T);
}
