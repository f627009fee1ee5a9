//! Expressions that differ only in the sign of a zero constant are different programs:
//! `x + 0.0` is +0.0 at x = -0.0 and `x + -0.0` is -0.0, and `copysign` shows it. The
//! lowering must not merge them (as the derived `==` on expressions would, since
//! `0.0 == -0.0`), nor call their product a square.

mod common;

use common::*;

#[test]
fn branches_that_assign_zeros_of_two_signs_keep_them() {
    let src = pred("    v = 0.0 if x > 0 else -0.0\n    return math.copysign(1.0, v) > 0\n");
    assert_eq!(run(&src, 1.0, 0.0, 0.0), T);
    assert_eq!(run(&src, -1.0, 0.0, 0.0), F);
}

#[test]
fn a_product_of_two_signs_of_zero_is_no_square() {
    // At x = -0.0 the first sign is 1 and the second -1: (-1) ** 0.5 is a complex number, and comparing
    // it a TypeError, which only a product known to be a square (never negative)
    // could rule out.
    let src = pred(
        "    return (math.copysign(1.0, x + 0.0) * math.copysign(1.0, x + -0.0)) ** 0.5 > 0\n",
    );
    assert_eq!(run(&src, -0.0, 0.0, 0.0), V::Raised(ErrKind::Type));
    assert_eq!(run(&src, 1.0, 0.0, 0.0), T);
}
