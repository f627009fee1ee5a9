//! Subtle points of comprehensions and break/continue: what is (not) evaluated, where
//! names end up, and what stays refused.

mod common;

use common::*;

#[test]
fn all_stops_at_the_first_falsy_element() {
    let src = "import math\ndef is_in_constraints_a(x, y, z):\n    return all(math.log(x - k) > -1 for k in (0.0, 1.0))\n";
    // log(0.1) < -1: the second element, log(-0.9), never runs.
    assert_eq!(run(src, 0.1, 0.0, 0.0), F);
    assert_eq!(run(src, 0.5, 0.0, 0.0), V::Raised(ErrKind::MathDomain));
    assert_eq!(run(src, 3.0, 0.0, 0.0), T);
}

#[test]
fn any_skips_later_filters_too() {
    let src = "def is_in_constraints_a(x, y, z):\n    return any(v > 0 for v in (x, y) if 1 / v)\n";
    assert_eq!(run(src, 1.0, 0.0, 0.0), T);
    assert_eq!(run(src, -1.0, 0.0, 0.0), V::Raised(ErrKind::ZeroDivision));
    assert_eq!(run(src, -1.0, -2.0, 0.0), F);
}

#[test]
fn a_list_comprehension_is_eager_a_generator_is_not() {
    let lc =
        "def is_in_constraints_a(x, y, z):\n    return any([1 / (v - 1) > 0 for v in (x, y)])\n";
    let ge = "def is_in_constraints_a(x, y, z):\n    return any(1 / (v - 1) > 0 for v in (x, y))\n";
    assert_eq!(run(lc, 2.0, 1.0, 0.0), V::Raised(ErrKind::ZeroDivision));
    assert_eq!(run(ge, 2.0, 1.0, 0.0), T);
}

#[test]
fn any_and_all_return_real_bools() {
    let src = "def is_in_constraints_a(x, y, z):\n    return any(v for v in (x, y))\n";
    assert_eq!(run(src, 0.0, 2.0, 0.0), T);
    assert_eq!(run(src, 0.0, 0.0, 0.0), F);
    let src = "def is_in_constraints_a(x, y, z):\n    return all([])\n";
    assert_eq!(run(src, 0.0, 0.0, 0.0), T);
}

#[test]
fn min_of_an_empty_filtered_generator_raises() {
    let src = "def is_in_constraints_a(x, y, z):\n    return min(v for v in (x, y) if v > 0) > 1\n";
    assert_eq!(run(src, -1.0, -1.0, 0.0), V::Raised(ErrKind::Value));
    assert_eq!(run(src, 2.0, -1.0, 0.0), T);
    assert_eq!(run(src, 2.0, 0.5, 0.0), F);
}

#[test]
fn len_of_a_generator_is_a_type_error() {
    let src = "def is_in_constraints_a(x, y, z):\n    return len(v for v in (x, y)) == 2\n";
    assert_eq!(run(src, 0.0, 0.0, 0.0), V::Raised(ErrKind::Type));
    let src = "def is_in_constraints_a(x, y, z):\n    return len([v for v in (x, y) if v]) == 2\n";
    assert_eq!(run(src, 1.0, 1.0, 0.0), T);
    assert_eq!(run(src, 1.0, 0.0, 0.0), F);
}

#[test]
fn comprehension_names_do_not_leak() {
    let src = "def is_in_constraints_a(x, y, z):\n    v = 5.0\n    ds = [v for v in (1.0, 2.0)]\n    return v == 5.0 and ds[1] == 2.0\n";
    assert_eq!(run(src, 0.0, 0.0, 0.0), T);
    // k is not a local of the function: reading it after the comprehension is a NameError.
    let src = "def is_in_constraints_a(x, y, z):\n    ks = [k for k in (1, 2)]\n    return k > 0\n";
    assert_eq!(run(src, 0.0, 0.0, 0.0), V::Raised(ErrKind::Explicit));
    // The first iterable is evaluated in the enclosing scope.
    let src = "def is_in_constraints_a(x, y, z):\n    v = (x, y)\n    return sum(v * 2 for v in v) == 2 * (x + y)\n";
    assert_eq!(run(src, 1.0, 2.0, 0.0), T);
}

#[test]
fn for_else_runs_only_without_break() {
    let src = "def is_in_constraints_a(x, y, z):\n    r = 0\n    for k in (1, 2, 3):\n        r = k\n        if x < k:\n            break\n    else:\n        r = 99\n    return r == 2 or r == 99 and y > 0\n";
    assert_eq!(run(src, 1.5, 0.0, 0.0), T);
    assert_eq!(run(src, 0.5, 1.0, 0.0), F);
    assert_eq!(run(src, 10.0, 1.0, 0.0), T);
    assert_eq!(run(src, 10.0, -1.0, 0.0), F);
}

#[test]
fn continue_skips_the_rest_of_the_iteration() {
    let src = "def is_in_constraints_a(x, y, z):\n    n = 0\n    for k in range(5):\n        if k == x:\n            continue\n        n += 1\n    return n == 4\n";
    assert_eq!(run(src, 2.0, 0.0, 0.0), T);
    assert_eq!(run(src, 7.0, 0.0, 0.0), F);
}

#[test]
fn break_in_an_inner_else_leaves_the_outer_loop() {
    let src = "def is_in_constraints_a(x, y, z):\n    for a in (1.0, 2.0):\n        for b in (x, y):\n            if b == a:\n                break\n        else:\n            continue\n        return a > 1.5\n    return False\n";
    assert_eq!(run(src, 2.0, 0.0, 0.0), T);
    assert_eq!(run(src, 1.0, 0.0, 0.0), F);
    assert_eq!(run(src, 0.0, 0.0, 0.0), F);
}

#[test]
fn break_inside_an_inlined_helper_loop() {
    let src = "def first_above(v, lim):\n    for i, t in enumerate(v):\n        if t > lim:\n            return i\n        if t < -lim:\n            break\n    return -1\ndef is_in_constraints_a(x, y, z):\n    return first_above((x, y, z), 1.0) == 1\n";
    assert_eq!(run(src, 0.0, 2.0, 0.0), T);
    assert_eq!(run(src, -2.0, 2.0, 0.0), F);
    assert_eq!(run(src, 2.0, 2.0, 0.0), F);
}

#[test]
fn what_stays_refused() {
    let r = refused(
        "def is_in_constraints_a(x, y, z):\n    g = (v for v in (x, y))\n    return any(g)\n",
    );
    assert!(r.contains("generator expression"), "{r}");
    let r = refused("def is_in_constraints_a(x, y, z):\n    ds = [v for v in (x, y) if v > 0]\n    return ds[0] > 1\n");
    assert!(r.contains("depends on the point"), "{r}");
    // int 0 when nothing passes, a float otherwise.
    let r = refused(
        "def is_in_constraints_a(x, y, z):\n    return sum(v for v in (x, y) if v > 0) > 1\n",
    );
    assert!(r.contains("depending on the point"), "{r}");
    let r = refused("def is_in_constraints_a(x, y, z):\n    return any(v for v in range(x))\n");
    assert!(r.contains("range"), "{r}");
}
