//! Subtle points of try/except, names unbound on some paths, while loops, lambdas,
//! strings and recursion: which raises a handler catches, and what stays refused.

mod common;

use common::*;

#[test]
fn value_error_handler_catches_math_domain_only() {
    let src = pred("    try:\n        return math.sqrt(x) < 1 / y\n    except ValueError:\n        return True\n");
    assert_eq!(run(&src, -1.0, 1.0, 0.0), T);
    // 1 / 0 is a ZeroDivisionError: not a ValueError.
    assert_eq!(run(&src, 1.0, 0.0, 0.0), V::Raised(ErrKind::ZeroDivision));
    assert_eq!(run(&src, 4.0, 1.0, 0.0), F);
}

#[test]
fn arithmetic_error_catches_zero_division_and_overflow() {
    let src = pred("    try:\n        v = math.exp(x) / y\n    except ArithmeticError:\n        v = -1.0\n    return v < 0\n");
    assert_eq!(run(&src, 1.0, 0.0, 0.0), T);
    assert_eq!(run(&src, 1000.0, 1.0, 0.0), T);
    assert_eq!(run(&src, 1.0, 1.0, 0.0), F);
    let src = pred("    try:\n        v = math.log(x)\n    except ArithmeticError:\n        v = -1.0\n    return v < 0\n");
    assert_eq!(run(&src, -1.0, 0.0, 0.0), V::Raised(ErrKind::MathDomain));
}

#[test]
fn int_overflow_is_never_caught() {
    let src = pred("    try:\n        k = int(x) * 4611686018427387904\n        return k > 0\n    except:\n        return False\n");
    // Python goes on with a big int: the point goes to the interpreter.
    assert_eq!(run(&src, 5.0, 0.0, 0.0), V::Raised(ErrKind::IntOverflow));
    assert_eq!(run(&src, 0.0, 0.0, 0.0), F);
    // int(inf) is an OverflowError, which a bare except does catch.
    assert_eq!(run(&src, f64::INFINITY, 0.0, 0.0), F);
    let src = pred("    try:\n        return int(x) * 4611686018427387904 > 0\n    except Exception:\n        return False\n");
    assert_eq!(run(&src, -3.0, 0.0, 0.0), V::Raised(ErrKind::IntOverflow));
}

#[test]
fn raise_in_inlined_helper_reaches_the_callers_handler() {
    let src = "import math\ndef h(v):\n    w = v * 2\n    return math.sqrt(w)\ndef is_in_constraints_a(x, y, z):\n    r = 1.0\n    try:\n        r = 3.0\n        d = h(x)\n        r = d\n    except ValueError:\n        return r == 3.0\n    return r < 2\n";
    // The handler sees r as it was when the helper raised.
    assert_eq!(run(src, -1.0, 0.0, 0.0), T);
    assert_eq!(run(src, 1.0, 0.0, 0.0), T);
    assert_eq!(run(src, 8.0, 0.0, 0.0), F);
}

#[test]
fn handlers_in_order_else_and_handler_raises_are_not_caught() {
    let src = pred("    try:\n        q = 1 / x\n    except TypeError:\n        return True\n    except (ValueError, ZeroDivisionError):\n        q = 1 / y\n    else:\n        q = math.log(q)\n    return q > 0\n");
    assert_eq!(run(&src, 0.0, 2.0, 0.0), T);
    // The raise in the handler ends the point.
    assert_eq!(run(&src, 0.0, 0.0, 0.0), V::Raised(ErrKind::ZeroDivision));
    // The else clause is not protected by the handlers.
    assert_eq!(run(&src, -1.0, 0.0, 0.0), V::Raised(ErrKind::MathDomain));
    assert_eq!(run(&src, 0.5, 0.0, 0.0), T);
}

#[test]
fn index_error_is_not_a_value_error() {
    let src = pred("    t = (1.0, 2.0)\n    try:\n        if x > 0:\n            return t[2] > 0\n        return math.log(x) > 0\n    except ValueError:\n        return True\n");
    assert_eq!(run(&src, 1.0, 0.0, 0.0), V::Raised(ErrKind::Value));
    assert_eq!(run(&src, -1.0, 0.0, 0.0), T);
    let src = pred("    try:\n        if x > 0:\n            return (1.0, 2.0)[2] > 0\n    except LookupError:\n        return True\n    return False\n");
    assert_eq!(run(&src, 1.0, 0.0, 0.0), T);
}

#[test]
fn unbound_on_one_path_only() {
    let src = pred("    if x > 0:\n        r = 1.0\n    return y < r\n");
    assert_eq!(run(&src, 1.0, 0.0, 0.0), T);
    assert_eq!(run(&src, 1.0, 2.0, 0.0), F);
    assert_eq!(run(&src, -1.0, 0.0, 0.0), V::Raised(ErrKind::Explicit));
    // UnboundLocalError is a NameError; a missing import is a NameError only.
    let src = "def is_in_constraints_a(x, y, z):\n    if x > 0:\n        r = 1.0\n    try:\n        return r > 0\n    except UnboundLocalError:\n        return False\n";
    assert_eq!(run(src, -1.0, 0.0, 0.0), F);
    let src = "def is_in_constraints_a(x, y, z):\n    try:\n        return math.sqrt(x) > 0\n    except UnboundLocalError:\n        return False\n";
    assert_eq!(run(src, 1.0, 0.0, 0.0), V::Raised(ErrKind::Explicit));
    let src = "def is_in_constraints_a(x, y, z):\n    try:\n        return math.sqrt(x) > 0\n    except NameError:\n        return False\n";
    assert_eq!(run(src, 1.0, 0.0, 0.0), F);
}

#[test]
fn finally_and_unknown_raises() {
    let src = pred("    try:\n        return x > 0\n    except ValueError:\n        return False\n    finally:\n        y = 1\n");
    assert!(refused(&src).contains("finally"));
    let src = pred("    try:\n        assert x > 0\n        v = 1.0\n    except AssertionError:\n        v = 2.0\n    finally:\n        v = v * 3\n    return v > 4\n");
    assert_eq!(run(&src, 1.0, 0.0, 0.0), F);
    assert_eq!(run(&src, -1.0, 0.0, 0.0), T);
    let src = pred("    try:\n        if x > 0:\n            raise\n    except Exception:\n        return True\n    return False\n");
    assert!(refused(&src).contains("class is not known"));
    let src = pred("    try:\n        if x > 0:\n            raise KeyError\n    except:\n        return True\n    return False\n");
    assert_eq!(run(&src, 1.0, 0.0, 0.0), T);
}

#[test]
fn lambdas_read_their_closure_at_call_time() {
    let src = "def is_in_constraints_a(x, y, z):\n    k = 1.0\n    f = lambda v, s=k: v * k + s\n    k = 2.0\n    return f(x) > 3\n";
    // k is read at call time (2.0), the default s when defined (1.0).
    assert_eq!(run(src, 1.5, 0.0, 0.0), T);
    assert_eq!(run(src, 0.9, 0.0, 0.0), F);
    let src = "def is_in_constraints_a(x, y, z):\n    f = lambda: k > 0\n    if x > 0:\n        k = x\n    return f()\n";
    assert_eq!(run(src, 1.0, 0.0, 0.0), T);
    assert_eq!(run(src, -1.0, 0.0, 0.0), V::Raised(ErrKind::Explicit));
}

#[test]
fn while_loops_unroll_when_the_condition_is_known() {
    let src = "def is_in_constraints_a(x, y, z):\n    i = 0\n    s = 0.0\n    while i < 5:\n        i += 1\n        if i == 2:\n            continue\n        s += x\n        if s > 2:\n            break\n    else:\n        return False\n    return s > 2 and i < 5\n";
    assert_eq!(run(src, 0.1, 0.0, 0.0), F);
    assert_eq!(run(src, 1.5, 0.0, 0.0), T);
    assert_eq!(run(src, 0.8, 0.0, 0.0), V::Forbidden);
    let src = "def is_in_constraints_a(x, y, z):\n    i = 0\n    while True:\n        i += 1\n    return x > i\n";
    assert!(refused(src).contains("more than 256"));
    let src = "def is_in_constraints_a(x, y, z):\n    while x > 0:\n        x -= 1\n    return x > -0.5\n";
    assert!(refused(src).contains("depends on the point"));
}

#[test]
fn strings_fold_and_recursion_unrolls() {
    let src = "MODE = 'a'\ndef is_in_constraints_a(x, y, z):\n    m = 'b'\n    return (MODE == 'a') and (m != MODE) and (m in ('b', 'c')) and x > 0 and MODE != 1\n";
    assert_eq!(run(src, 1.0, 0.0, 0.0), T);
    let src = "def is_in_constraints_a(x, y, z):\n    return 'a' + 'b' == x\n";
    assert!(refused(src).contains("str"));
    let src = "def f(n, v):\n    return v if n == 0 else f(n - 1, v * v)\ndef is_in_constraints_a(x, y, z):\n    return f(2, x) > 16\n";
    assert_eq!(run(src, 2.5, 0.0, 0.0), T);
    assert_eq!(run(src, 1.5, 0.0, 0.0), F);
}
