//! The one float library of stpr's predicates. The compiled tier imports these (the
//! host defines them for the compiled module), the reference evaluator calls them, and
//! the interpreted guest's `math` module should call them too, so every tier gives the
//! same bits. Transcendentals are the `libm` crate (a port of musl); where CPython does
//! not call the C library (hypot/dist, `%`, `//`) this is a port of CPython 3.11's code.

use crate::Fun;

/// Our own (see [`crate::exp`]): compiled predicates run it inline.
pub fn exp(x: f64) -> f64 {
    crate::exp::exp(x)
}
pub fn log(x: f64) -> f64 {
    libm::log(x)
}
pub fn log2(x: f64) -> f64 {
    libm::log2(x)
}
pub fn log10(x: f64) -> f64 {
    libm::log10(x)
}
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}
pub fn tan(x: f64) -> f64 {
    libm::tan(x)
}
pub fn asin(x: f64) -> f64 {
    libm::asin(x)
}
pub fn acos(x: f64) -> f64 {
    libm::acos(x)
}
pub fn atan(x: f64) -> f64 {
    libm::atan(x)
}
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}
pub fn pow(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}
pub fn fmod(x: f64, y: f64) -> f64 {
    libm::fmod(x, y)
}
pub fn hypot(x: f64, y: f64) -> f64 {
    libm::hypot(x, y)
}

/// Python's `x % y` for floats, `y != 0` (CPython `float_rem`).
pub fn py_mod(x: f64, y: f64) -> f64 {
    let m = fmod(x, y);
    if m != 0.0 {
        if (y < 0.0) != (m < 0.0) {
            m + y
        } else {
            m
        }
    } else {
        0.0f64.copysign(y)
    }
}

/// Python's `x // y` for floats, `y != 0` (CPython `_float_div_mod`).
pub fn py_floordiv(x: f64, y: f64) -> f64 {
    let mut m = fmod(x, y);
    let mut div = (x - m) / y;
    if m != 0.0 {
        if (y < 0.0) != (m < 0.0) {
            m += y;
            div -= 1.0;
        }
    } else {
        m = 0.0f64.copysign(y);
    }
    let _ = m;
    if div != 0.0 {
        let mut fl = div.floor();
        if div - fl > 0.5 {
            fl += 1.0;
        }
        fl
    } else {
        0.0f64.copysign(x / y)
    }
}

/// CPython 3.11 `math.hypot(*v)` / `math.dist`: `vector_norm` with Dekker products,
/// accurate to within an ulp and not what C `hypot` returns.
pub fn norm(v: &[f64]) -> f64 {
    let mut max = 0.0f64;
    let mut found_nan = false;
    let mut a = [0.0f64; 8];
    let n = v.len().min(8);
    for i in 0..n {
        let x = v[i].abs();
        found_nan |= x.is_nan();
        if x > max {
            max = x;
        }
        a[i] = x;
    }
    vector_norm(&mut a[..n], max, found_nan)
}

fn vector_norm(vec: &mut [f64], max: f64, found_nan: bool) -> f64 {
    if max.is_infinite() {
        return max;
    }
    if found_nan {
        return f64::NAN;
    }
    if max == 0.0 || vec.len() <= 1 {
        return max;
    }
    let (_, max_e) = libm::frexp(max);
    if max_e < -1023 {
        for x in vec.iter_mut() {
            *x /= f64::MIN_POSITIVE;
        }
        return f64::MIN_POSITIVE * vector_norm(vec, max / f64::MIN_POSITIVE, found_nan);
    }
    let scale = libm::ldexp(1.0, -max_e);
    let (mut csum, mut frac1, mut frac2) = (1.0f64, 0.0f64, 0.0f64);
    for &x in vec.iter() {
        let x = x * scale;
        let (hi, lo) = dl_mul(x, x);
        let (shi, slo) = dl_fast_sum(csum, hi);
        csum = shi;
        frac1 += lo;
        frac2 += slo;
    }
    let mut h = (csum - 1.0 + (frac1 + frac2)).sqrt();
    let (hi, lo) = dl_mul(-h, h);
    let (shi, slo) = dl_fast_sum(csum, hi);
    csum = shi;
    frac1 += lo;
    frac2 += slo;
    let x = csum - 1.0 + (frac1 + frac2);
    h += x / (2.0 * h);
    h / scale
}

fn dl_fast_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let z = x - a;
    (x, b - z)
}

fn dl_split(x: f64) -> (f64, f64) {
    let t = x * 134217729.0;
    let hi = t - (t - x);
    (hi, x - hi)
}

fn dl_mul(x: f64, y: f64) -> (f64, f64) {
    let (xh, xl) = dl_split(x);
    let (yh, yl) = dl_split(y);
    let p = xh * yh;
    let q = xh * yl + xl * yh;
    let z = p + q;
    let zz = p - z + q + xl * yl;
    (z, zz)
}

/// Python int `//` (floor), `b != 0`; `MIN // -1` wraps (the lowering checks it first,
/// but an evaluator may compute both sides of a select).
pub fn i_floordiv(a: i64, b: i64) -> i64 {
    let q = a.wrapping_div(b);
    if (a.wrapping_rem(b) != 0) && ((a < 0) != (b < 0)) {
        q - 1
    } else {
        q
    }
}

/// Python int `%` (sign of the divisor), `b != 0`.
pub fn i_mod(a: i64, b: i64) -> i64 {
    let r = a.wrapping_rem(b);
    if r != 0 && ((r < 0) != (b < 0)) {
        r + b
    } else {
        r
    }
}

/// Exact `int <=> float`: -1, 0, 1, or 2 (unordered) when `f` is NaN.
pub fn i_cmp_f(i: i64, f: f64) -> i64 {
    const TWO63: f64 = 9_223_372_036_854_775_808.0;
    if f.is_nan() {
        return 2;
    }
    if f >= TWO63 {
        return -1;
    }
    if f < -TWO63 {
        return 1;
    }
    let t = f.trunc();
    let ti = t as i64;
    if i != ti {
        return if i < ti { -1 } else { 1 };
    }
    let frac = f - t;
    if frac > 0.0 {
        -1
    } else if frac < 0.0 {
        1
    } else {
        0
    }
}

/// A float argument list's value for `fun` (all args already converted).
pub fn call_f(fun: Fun, a: &[f64]) -> f64 {
    match fun {
        Fun::Exp => exp(a[0]),
        Fun::Log => log(a[0]),
        Fun::Log2 => log2(a[0]),
        Fun::Log10 => log10(a[0]),
        Fun::Sin => sin(a[0]),
        Fun::Cos => cos(a[0]),
        Fun::Tan => tan(a[0]),
        Fun::Asin => asin(a[0]),
        Fun::Acos => acos(a[0]),
        Fun::Atan => atan(a[0]),
        Fun::Atan2 => atan2(a[0], a[1]),
        Fun::Pow => pow(a[0], a[1]),
        Fun::Fmod => fmod(a[0], a[1]),
        Fun::Hypot => hypot(a[0], a[1]),
        Fun::Norm2 | Fun::Norm3 | Fun::Norm4 => norm(a),
        Fun::PyMod => py_mod(a[0], a[1]),
        Fun::PyFloorDiv => py_floordiv(a[0], a[1]),
        _ => f64::NAN,
    }
}
