//! The `math` module predicates may import.
//!
//! Hand-written over stpr_ir::mathlib (the compiled tier's math, so both tiers give
//! the same bits; `libm` for the few functions the compiled tier never calls) instead of taken from rustpython-stdlib: that crate
//! brings dozens of modules (and C libraries) a predicate must never see, and their
//! code stays in the module even when they are not registered.
//! Errors follow CPython: a domain error is `ValueError("math domain error")`,
//! an overflow is `OverflowError("math range error")`.
//!
//! Transcendental values can differ from CPython's (which calls glibc) in the last
//! bits; exceptions and special values are CPython 3.11's. Measured against CPython
//! over 45,000 arguments each: erf within 1 ulp, erfc 3, exp2 1, cbrt 3 (glibc's cbrt
//! is that far from the true cube root; libm's is correctly rounded there), gamma 5
//! (CPython's Lanczos code, on libm's exp/pow), lgamma 3 ulps of the terms its formula
//! subtracts (near its zeros, such as x = 1, 2 or -2.457, that is many ulps of the
//! result, in CPython's as much as in this one). Bit for bit: fsum (exactly rounded),
//! remainder, frexp, ldexp, modf, nextafter, ulp, and the int functions (exact).

pub(crate) use math::module_def;

use stpr_ir::mathlib as M;

#[rustpython_vm::pymodule]
mod math {
    use super::Int;
    use rustpython_vm::{
        builtins::{PyBaseExceptionRef, PyInt, PyIntRef},
        function::{ArgIndex, ArgIntoFloat, ArgIterable, FuncArgs, OptionalArg, PosArgs},
        AsObject, FromArgs, PyObjectRef, PyResult, TryFromObject, VirtualMachine,
    };
    use stpr_ir::mathlib as M;

    #[pyattr(name = "pi")]
    const PI: f64 = std::f64::consts::PI;
    #[pyattr(name = "e")]
    const E: f64 = std::f64::consts::E;
    #[pyattr(name = "tau")]
    const TAU: f64 = std::f64::consts::TAU;
    #[pyattr(name = "inf")]
    const INF: f64 = f64::INFINITY;
    #[pyattr(name = "nan")]
    const NAN: f64 = f64::NAN;

    fn domain(vm: &VirtualMachine) -> PyBaseExceptionRef {
        vm.new_value_error("math domain error".to_owned())
    }

    /// Applies `f` to a finite input; a non-finite result from a finite input is an error,
    /// as in CPython (NaN means a domain error, infinity a range error).
    fn checked(x: f64, r: f64, can_overflow: bool, vm: &VirtualMachine) -> PyResult<f64> {
        if r.is_nan() && !x.is_nan() {
            return Err(domain(vm));
        }
        if r.is_infinite() && x.is_finite() {
            return Err(if can_overflow {
                vm.new_overflow_error("math range error".to_owned())
            } else {
                domain(vm)
            });
        }
        Ok(r)
    }

    fn to_int(x: f64, vm: &VirtualMachine) -> PyResult {
        // int(float) gives CPython's own errors for inf and nan.
        vm.ctx
            .types
            .int_type
            .to_owned()
            .as_object()
            .call((vm.ctx.new_float(x),), vm)
    }

    #[pyfunction]
    fn sqrt(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, x.sqrt(), false, vm)
    }
    #[pyfunction]
    fn exp(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, M::exp(x), true, vm)
    }
    #[pyfunction]
    fn expm1(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, libm::expm1(x), true, vm)
    }
    #[pyfunction]
    fn log(x: ArgIntoFloat, base: OptionalArg<ArgIntoFloat>, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        if x <= 0.0 {
            return Err(domain(vm));
        }
        match base {
            OptionalArg::Present(b) => {
                let b = b.into_float();
                if b <= 0.0 || b == 1.0 {
                    return Err(if b == 1.0 {
                        vm.new_zero_division_error("float division by zero".to_owned())
                    } else {
                        domain(vm)
                    });
                }
                Ok(M::log(x) / M::log(b))
            }
            OptionalArg::Missing => Ok(M::log(x)),
        }
    }
    #[pyfunction]
    fn log10(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        if x <= 0.0 {
            return Err(domain(vm));
        }
        Ok(M::log10(x))
    }
    #[pyfunction]
    fn log2(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        if x <= 0.0 {
            return Err(domain(vm));
        }
        Ok(M::log2(x))
    }
    #[pyfunction]
    fn log1p(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        if x <= -1.0 {
            return Err(domain(vm));
        }
        Ok(libm::log1p(x))
    }
    #[pyfunction]
    fn pow(x: ArgIntoFloat, y: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        // CPython 3.11's math_pow: IEEE specials first (no errors), then libm's pow on
        // finite operands, a NaN result a ValueError, an infinite one a ValueError
        // from a zero base and an OverflowError otherwise.
        let (x, y) = (x.into_float(), y.into_float());
        if !x.is_finite() || !y.is_finite() {
            return Ok(if x.is_nan() {
                if y == 0.0 {
                    1.0
                } else {
                    x
                }
            } else if y.is_nan() {
                if x == 1.0 {
                    1.0
                } else {
                    y
                }
            } else if x.is_infinite() {
                let odd_y = y.is_finite() && y.abs() % 2.0 == 1.0;
                if y > 0.0 {
                    if odd_y {
                        x
                    } else {
                        x.abs()
                    }
                } else if y == 0.0 {
                    1.0
                } else if odd_y {
                    0f64.copysign(x)
                } else {
                    0.0
                }
            } else if x.abs() == 1.0 {
                1.0
            } else if (y > 0.0 && x.abs() > 1.0) || (y < 0.0 && x.abs() < 1.0) {
                f64::INFINITY
            } else {
                0.0
            });
        }
        let r = M::pow(x, y);
        if r.is_nan() || (r.is_infinite() && x == 0.0) {
            return Err(domain(vm));
        }
        if r.is_infinite() {
            return Err(vm.new_overflow_error("math range error".to_owned()));
        }
        Ok(r)
    }

    #[pyfunction]
    fn sin(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        if x.is_infinite() {
            return Err(domain(vm));
        }
        Ok(M::sin(x))
    }
    #[pyfunction]
    fn cos(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        if x.is_infinite() {
            return Err(domain(vm));
        }
        Ok(M::cos(x))
    }
    #[pyfunction]
    fn tan(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        if x.is_infinite() {
            return Err(domain(vm));
        }
        Ok(M::tan(x))
    }
    #[pyfunction]
    fn asin(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, M::asin(x), false, vm)
    }
    #[pyfunction]
    fn acos(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, M::acos(x), false, vm)
    }
    #[pyfunction]
    fn atan(x: ArgIntoFloat) -> f64 {
        M::atan(x.into_float())
    }
    #[pyfunction]
    fn atan2(y: ArgIntoFloat, x: ArgIntoFloat) -> f64 {
        M::atan2(y.into_float(), x.into_float())
    }
    #[pyfunction]
    fn sinh(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, libm::sinh(x), true, vm)
    }
    #[pyfunction]
    fn cosh(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, libm::cosh(x), true, vm)
    }
    #[pyfunction]
    fn tanh(x: ArgIntoFloat) -> f64 {
        libm::tanh(x.into_float())
    }
    #[pyfunction]
    fn asinh(x: ArgIntoFloat) -> f64 {
        libm::asinh(x.into_float())
    }
    #[pyfunction]
    fn acosh(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, libm::acosh(x), false, vm)
    }
    #[pyfunction]
    fn atanh(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        if x.abs() >= 1.0 {
            return Err(domain(vm));
        }
        Ok(libm::atanh(x))
    }
    #[pyfunction]
    fn degrees(x: ArgIntoFloat) -> f64 {
        x.into_float().to_degrees()
    }
    #[pyfunction]
    fn radians(x: ArgIntoFloat) -> f64 {
        x.into_float().to_radians()
    }

    #[pyfunction]
    fn hypot(coords: PosArgs<ArgIntoFloat>) -> f64 {
        let v: Vec<f64> = coords.into_iter().map(|c| c.into_float()).collect();
        norm(&v)
    }
    #[pyfunction]
    fn dist(p: Vec<ArgIntoFloat>, q: Vec<ArgIntoFloat>, vm: &VirtualMachine) -> PyResult<f64> {
        if p.len() != q.len() {
            return Err(vm.new_value_error(
                "both points must have the same number of dimensions".to_owned(),
            ));
        }
        let d: Vec<f64> = p
            .into_iter()
            .zip(q)
            .map(|(a, b)| a.into_float() - b.into_float())
            .collect();
        Ok(norm(&d))
    }
    fn norm(v: &[f64]) -> f64 {
        // CPython's vector_norm (hypot/dist), the same code as the compiled tier's.
        M::norm(v)
    }

    #[pyfunction]
    fn fabs(x: ArgIntoFloat) -> f64 {
        x.into_float().abs()
    }
    #[pyfunction]
    fn floor(x: PyObjectRef, vm: &VirtualMachine) -> PyResult<PyObjectRef> {
        rounded(x, f64::floor, vm)
    }
    #[pyfunction]
    fn ceil(x: PyObjectRef, vm: &VirtualMachine) -> PyResult<PyObjectRef> {
        rounded(x, f64::ceil, vm)
    }
    #[pyfunction]
    fn trunc(x: PyObjectRef, vm: &VirtualMachine) -> PyResult<PyObjectRef> {
        rounded(x, f64::trunc, vm)
    }
    /// floor/ceil/trunc: an int (or bool) is its own value as an int, exactly, as in
    /// CPython (int's __floor__); anything else goes through float.
    fn rounded(x: PyObjectRef, f: fn(f64) -> f64, vm: &VirtualMachine) -> PyResult<PyObjectRef> {
        if let Some(i) = x.downcast_ref::<rustpython_vm::builtins::PyInt>() {
            return Ok(vm.ctx.new_int(i.as_bigint().clone()).into());
        }
        let v = ArgIntoFloat::try_from_object(vm, x)?.into_float();
        to_int(f(v), vm)
    }
    #[pyfunction]
    fn copysign(x: ArgIntoFloat, y: ArgIntoFloat) -> f64 {
        x.into_float().copysign(y.into_float())
    }
    #[pyfunction]
    fn fmod(x: ArgIntoFloat, y: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let (x, y) = (x.into_float(), y.into_float());
        if y == 0.0 || x.is_infinite() {
            if !x.is_nan() && !y.is_nan() {
                return Err(domain(vm));
            }
        }
        Ok(M::fmod(x, y))
    }
    #[pyfunction]
    fn isnan(x: ArgIntoFloat) -> bool {
        x.into_float().is_nan()
    }
    #[pyfunction]
    fn isinf(x: ArgIntoFloat) -> bool {
        x.into_float().is_infinite()
    }
    #[pyfunction]
    fn isfinite(x: ArgIntoFloat) -> bool {
        x.into_float().is_finite()
    }
    /// CPython's `math.isclose(a, b, *, rel_tol=1e-09, abs_tol=0.0)`.
    #[pyfunction]
    fn isclose(args: FuncArgs, vm: &VirtualMachine) -> PyResult<bool> {
        let mut pos = args.args.into_iter();
        let (Some(a), Some(b), None) = (pos.next(), pos.next(), pos.next()) else {
            return Err(
                vm.new_type_error("isclose() takes exactly 2 positional arguments".to_owned())
            );
        };
        let float = |o: PyObjectRef| -> PyResult<f64> {
            Ok(ArgIntoFloat::try_from_object(vm, o)?.into_float())
        };
        let (a, b) = (float(a)?, float(b)?);
        let (mut rel_tol, mut abs_tol) = (1e-9, 0.0);
        for (k, v) in args.kwargs {
            match k.as_str() {
                Ok("rel_tol") => rel_tol = float(v)?,
                Ok("abs_tol") => abs_tol = float(v)?,
                other => {
                    let name = other.unwrap_or("?");
                    return Err(vm.new_type_error(format!(
                        "isclose() got an unexpected keyword argument '{name}'"
                    )));
                }
            }
        }
        if rel_tol < 0.0 || abs_tol < 0.0 {
            return Err(vm.new_value_error("tolerances must be non-negative".to_owned()));
        }
        if a == b {
            return Ok(true);
        }
        if a.is_infinite() || b.is_infinite() {
            return Ok(false);
        }
        let d = (a - b).abs();
        Ok(d <= (rel_tol * b).abs() || d <= (rel_tol * a).abs() || d <= abs_tol)
    }
    fn overflow(vm: &VirtualMachine) -> PyBaseExceptionRef {
        vm.new_overflow_error("math range error".to_owned())
    }

    fn math_error(e: super::MathError, vm: &VirtualMachine) -> PyBaseExceptionRef {
        match e {
            super::MathError::Domain => domain(vm),
            super::MathError::Range => overflow(vm),
        }
    }

    #[pyfunction]
    fn fsum(values: ArgIterable<ArgIntoFloat>, vm: &VirtualMachine) -> PyResult<f64> {
        let error = |e: super::FsumError| match e {
            super::FsumError::Overflow => {
                vm.new_overflow_error("intermediate overflow in fsum".to_owned())
            }
            super::FsumError::InfMinusInf => vm.new_value_error("-inf + inf in fsum".to_owned()),
        };
        let mut sum = super::Fsum::new();
        // Item by item, as CPython: an overflow is reported before a later bad item.
        for v in values.iter(vm)? {
            sum.add(v?.into_float()).map_err(error)?;
        }
        sum.total().map_err(error)
    }

    #[derive(FromArgs)]
    struct ProdArgs {
        #[pyarg(positional)]
        iterable: ArgIterable,
        #[pyarg(named, optional)]
        start: OptionalArg<PyObjectRef>,
    }

    /// `math.prod(iterable, /, *, start=1)`: Python's own `*`, left to right.
    #[pyfunction]
    fn prod(args: ProdArgs, vm: &VirtualMachine) -> PyResult {
        let mut acc = match args.start {
            OptionalArg::Present(s) => s,
            OptionalArg::Missing => vm.ctx.new_int(1).into(),
        };
        for item in args.iterable.iter(vm)? {
            acc = vm._mul(&acc, &*item?)?;
        }
        Ok(acc)
    }

    #[pyfunction]
    fn remainder(x: ArgIntoFloat, y: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        // IEEE remainder is exact; an infinite x or a zero y is a domain error.
        let (x, y) = (x.into_float(), y.into_float());
        let r = libm::remainder(x, y);
        if r.is_nan() && !x.is_nan() && !y.is_nan() {
            return Err(domain(vm));
        }
        Ok(r)
    }

    #[pyfunction]
    fn erf(x: ArgIntoFloat) -> f64 {
        libm::erf(x.into_float())
    }
    #[pyfunction]
    fn erfc(x: ArgIntoFloat) -> f64 {
        libm::erfc(x.into_float())
    }
    #[pyfunction]
    fn gamma(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        super::gamma(x.into_float()).map_err(|e| math_error(e, vm))
    }
    #[pyfunction]
    fn lgamma(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        super::lgamma(x.into_float()).map_err(|e| math_error(e, vm))
    }
    #[pyfunction]
    fn cbrt(x: ArgIntoFloat) -> f64 {
        libm::cbrt(x.into_float())
    }
    #[pyfunction]
    fn exp2(x: ArgIntoFloat, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        checked(x, libm::exp2(x), true, vm)
    }
    #[pyfunction]
    fn frexp(x: ArgIntoFloat) -> (f64, i32) {
        let x = x.into_float();
        if x == 0.0 || !x.is_finite() {
            return (x, 0);
        }
        libm::frexp(x)
    }
    #[pyfunction]
    fn ldexp(x: ArgIntoFloat, i: PyObjectRef, vm: &VirtualMachine) -> PyResult<f64> {
        let x = x.into_float();
        // Only an int (bool included) is taken, not any object with __index__.
        let Some(i) = i.downcast_ref::<PyInt>() else {
            return Err(
                vm.new_type_error("Expected an int as second argument to ldexp.".to_owned())
            );
        };
        let i = i.as_bigint();
        if x == 0.0 || !x.is_finite() {
            return Ok(x);
        }
        // Any exponent past the i32 range is as good as infinite.
        let Some(e) = i.to_i64().and_then(|e| i32::try_from(e).ok()) else {
            return if i.is_negative() {
                Ok(0f64.copysign(x))
            } else {
                Err(overflow(vm))
            };
        };
        let r = libm::ldexp(x, e);
        if r.is_infinite() {
            return Err(overflow(vm));
        }
        Ok(r)
    }
    #[pyfunction]
    fn modf(x: ArgIntoFloat) -> (f64, f64) {
        let x = x.into_float();
        if x.is_infinite() {
            return (0f64.copysign(x), x);
        }
        libm::modf(x)
    }
    #[pyfunction]
    fn nextafter(x: ArgIntoFloat, y: ArgIntoFloat) -> f64 {
        libm::nextafter(x.into_float(), y.into_float())
    }
    #[pyfunction]
    fn ulp(x: ArgIntoFloat) -> f64 {
        let x = x.into_float().abs();
        if !x.is_finite() {
            return x;
        }
        let up = libm::nextafter(x, f64::INFINITY);
        if up.is_infinite() {
            // The largest float: the gap below it.
            return x - libm::nextafter(x, 0.0);
        }
        up - x
    }

    fn int(v: ArgIndex) -> PyIntRef {
        v.into_int_ref()
    }

    #[pyfunction]
    fn gcd(args: PosArgs<ArgIndex>, vm: &VirtualMachine) -> PyIntRef {
        let mut args = args.into_vec().into_iter().map(int);
        let Some(first) = args.next() else {
            return vm.ctx.new_int(0);
        };
        let mut g = first.as_bigint().clone().abs();
        for a in args {
            g = super::int_gcd(g, a.as_bigint().clone());
        }
        vm.ctx.new_int(g)
    }

    #[pyfunction]
    fn lcm(args: PosArgs<ArgIndex>, vm: &VirtualMachine) -> PyIntRef {
        let mut args = args.into_vec().into_iter().map(int);
        let Some(first) = args.next() else {
            return vm.ctx.new_int(1);
        };
        let mut l = first.as_bigint().clone().abs();
        for a in args {
            l = super::int_lcm(l, a.as_bigint().clone());
        }
        vm.ctx.new_int(l)
    }

    #[pyfunction]
    fn isqrt(n: ArgIndex, vm: &VirtualMachine) -> PyResult<PyIntRef> {
        let n = int(n);
        if n.as_bigint().is_negative() {
            return Err(vm.new_value_error("isqrt() argument must be nonnegative".to_owned()));
        }
        Ok(vm.ctx.new_int(n.as_bigint().sqrt()))
    }

    // factorial, perm and comb can be asked for results of gigabytes. They are not
    // capped below CPython's limits: the guest is wasm, so fuel is charged inside these
    // native loops and multiplications as anywhere else, and a result too big for the
    // point's fuel or the guest's memory ends the point as OutOfFuel or MemoryLimit
    // within its budget (runtime/tests/math_module.rs checks this).

    #[pyfunction]
    fn factorial(n: ArgIndex, vm: &VirtualMachine) -> PyResult<PyIntRef> {
        let n = int(n);
        let n = n.as_bigint();
        match n.to_i64() {
            Some(k) if k >= 0 => Ok(vm.ctx.new_int(like(n, super::int_factorial(k as u64)))),
            _ if !n.is_negative() => Err(vm.new_overflow_error(format!(
                "factorial() argument should not exceed {}",
                i64::MAX
            ))),
            _ => Err(vm.new_value_error("factorial() not defined for negative values".to_owned())),
        }
    }

    /// `v`, typed as `n` (the int type cannot be named here).
    fn like<T>(_n: &T, v: T) -> T {
        v
    }

    /// `(n, k)` as ints, both non-negative (CPython's checks and messages, in its order).
    fn n_and_k(n: ArgIndex, k: ArgIndex, vm: &VirtualMachine) -> PyResult<(PyIntRef, PyIntRef)> {
        let (n, k) = (int(n), int(k));
        if n.as_bigint().is_negative() {
            return Err(vm.new_value_error("n must be a non-negative integer".to_owned()));
        }
        if k.as_bigint().is_negative() {
            return Err(vm.new_value_error("k must be a non-negative integer".to_owned()));
        }
        Ok((n, k))
    }

    #[pyfunction]
    fn perm(
        n: ArgIndex,
        k: OptionalArg<Option<ArgIndex>>,
        vm: &VirtualMachine,
    ) -> PyResult<PyIntRef> {
        // perm(n) and perm(n, None) are n!.
        let OptionalArg::Present(Some(k)) = k else {
            return factorial(n, vm);
        };
        let (n, k) = n_and_k(n, k, vm)?;
        let (n, k) = (n.as_bigint(), k.as_bigint());
        if n < k {
            return Ok(vm.ctx.new_int(0));
        }
        let Some(k) = k.to_i64() else {
            return Err(vm.new_overflow_error(format!("k must not exceed {}", i64::MAX)));
        };
        Ok(vm.ctx.new_int(super::int_perm(n, k as u64)))
    }

    #[pyfunction]
    fn comb(n: ArgIndex, k: ArgIndex, vm: &VirtualMachine) -> PyResult<PyIntRef> {
        let (n, k) = n_and_k(n, k, vm)?;
        let (n, k) = (n.as_bigint(), k.as_bigint());
        if n < k {
            return Ok(vm.ctx.new_int(0));
        }
        let rest = n.clone() - k.clone();
        let k = if rest < *k { &rest } else { k };
        let Some(k) = k.to_i64() else {
            return Err(
                vm.new_overflow_error(format!("min(n - k, k) must not exceed {}", i64::MAX))
            );
        };
        let k = k as u64;
        let num = super::int_perm(n, k);
        Ok(vm.ctx.new_int(num / &like(n, super::int_factorial(k))))
    }
}

/// Why a float function of CPython's has no value: `ValueError("math domain error")`
/// or `OverflowError("math range error")`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum MathError {
    Domain,
    Range,
}

// Lanczos' approximation as CPython's gamma and lgamma use it (Boost's lanczos13m53
// coefficients, the same numbers as musl's tgamma): Gamma(x) is about
// lanczos_sum(x) * ((x + g - 0.5) / e)**(x - 0.5) / exp(g).
const LANCZOS_G: f64 = 6.024680040776729583740234375;
const LANCZOS_G_MINUS_HALF: f64 = 5.524680040776729583740234375;
const LANCZOS_NUM: [f64; 13] = [
    23531376880.410759688572007674451636754734846804940,
    42919803642.649098768957899047001988850926355848959,
    35711959237.355668049440185451547166705960488635843,
    17921034426.037209699919755754458931112671403265390,
    6039542586.3520280050642916443072979210699388420708,
    1439720407.3117216736632230727949123939715485786772,
    248874557.86205415651146038641322942321632125127801,
    31426415.585400194380614231628318205362874684987640,
    2876370.6289353724412254090516208496135991145378768,
    186056.26539522349504029498971604569928220784236328,
    8071.6720023658162106380029022722506138218516325024,
    210.82427775157934587250973392071336271166969580291,
    2.5066282746310002701649081771338373386264310793408,
];
/// x(x+1)...(x+11), lowest power first.
const LANCZOS_DEN: [f64; 13] = [
    0.0,
    39916800.0,
    120543840.0,
    150917976.0,
    105258076.0,
    45995730.0,
    13339535.0,
    2637558.0,
    357423.0,
    32670.0,
    1925.0,
    66.0,
    1.0,
];
const PI: f64 = std::f64::consts::PI;
const LOG_PI: f64 = 1.144729885849400174143427351353058711647;

/// (n-1)! for n in 1..=23: exact doubles, returned as gamma's value at the integers.
const GAMMA_INTEGRAL: [f64; 23] = {
    let mut t = [1.0; 23];
    let mut i = 1;
    while i < 23 {
        t[i] = t[i - 1] * i as f64;
        i += 1;
    }
    t
};

/// The rational function of Lanczos' sum, for x > 0; in 1/x from 5 on so that the
/// powers of x cannot overflow.
fn lanczos_sum(x: f64) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    if x < 5.0 {
        for i in (0..13).rev() {
            num = num * x + LANCZOS_NUM[i];
            den = den * x + LANCZOS_DEN[i];
        }
    } else {
        for i in 0..13 {
            num = num / x + LANCZOS_NUM[i];
            den = den / x + LANCZOS_DEN[i];
        }
    }
    num / den
}

/// sin(pi * x) for finite x, reduced mod 2 first so that it is exact at the integers
/// and half-integers.
fn sinpi(x: f64) -> f64 {
    let y = x.abs() % 2.0;
    let r = match (2.0 * y).round() as i32 {
        0 => M::sin(PI * y),
        1 => M::cos(PI * (y - 0.5)),
        // sin(pi * (1 - y)), not -sin(pi * (y - 1)): 0.0 rather than -0.0 at y = 1.
        2 => M::sin(PI * (1.0 - y)),
        3 => -M::cos(PI * (y - 1.5)),
        _ => M::sin(PI * (y - 2.0)),
    };
    1f64.copysign(x) * r
}

/// CPython's `math.gamma`: exact at the integers up to 23, Lanczos elsewhere with the
/// reflection formula for x < 0; a pole or -inf is a domain error.
fn gamma(x: f64) -> Result<f64, MathError> {
    if !x.is_finite() {
        return if x.is_nan() || x > 0.0 {
            Ok(x)
        } else {
            Err(MathError::Domain)
        };
    }
    if x == 0.0 {
        return Err(MathError::Domain);
    }
    if x == x.floor() {
        if x < 0.0 {
            return Err(MathError::Domain);
        }
        if x <= 23.0 {
            return Ok(GAMMA_INTEGRAL[x as usize - 1]);
        }
    }
    let ax = x.abs();
    if ax < 1e-20 {
        // Gamma(x) ~ 1/x; 1/x overflows for the smallest subnormals.
        let r = 1.0 / x;
        return if r.is_infinite() {
            Err(MathError::Range)
        } else {
            Ok(r)
        };
    }
    if ax > 200.0 {
        // Overflows above 171.62; below -200 it underflows to a signed zero.
        return if x < 0.0 {
            Ok(0.0 / sinpi(x))
        } else {
            Err(MathError::Range)
        };
    }
    let y = ax + LANCZOS_G_MINUS_HALF;
    // The rounding error of y, so that the power below can be corrected for it.
    let err = if ax > LANCZOS_G_MINUS_HALF {
        (y - ax) - LANCZOS_G_MINUS_HALF
    } else {
        (y - LANCZOS_G_MINUS_HALF) - ax
    };
    let z = err * LANCZOS_G / y;
    let r = if x < 0.0 {
        let mut r = -PI / sinpi(ax) / ax * M::exp(y) / lanczos_sum(ax);
        r -= z * r;
        if ax < 140.0 {
            r / M::pow(y, ax - 0.5)
        } else {
            // y**(ax - 0.5) overflows past 140: divide by its square root twice.
            let half = M::pow(y, ax / 2.0 - 0.25);
            r / half / half
        }
    } else {
        let mut r = lanczos_sum(ax) / M::exp(y);
        r += z * r;
        if ax < 140.0 {
            r * M::pow(y, ax - 0.5)
        } else {
            let half = M::pow(y, ax / 2.0 - 0.25);
            r * half * half
        }
    };
    if r.is_infinite() {
        Err(MathError::Range)
    } else {
        Ok(r)
    }
}

/// CPython's `math.lgamma`: log|Gamma(x)|, 0.0 at 1 and 2, +inf at both infinities, a
/// domain error at the poles.
fn lgamma(x: f64) -> Result<f64, MathError> {
    if !x.is_finite() {
        return Ok(if x.is_nan() { x } else { f64::INFINITY });
    }
    if x == x.floor() && x <= 2.0 {
        return if x <= 0.0 {
            Err(MathError::Domain)
        } else {
            Ok(0.0)
        };
    }
    let ax = x.abs();
    if ax < 1e-20 {
        return Ok(-M::log(ax));
    }
    let mut r = M::log(lanczos_sum(ax)) - LANCZOS_G;
    r += (ax - 0.5) * (M::log(ax + LANCZOS_G - 0.5) - 1.0);
    if x < 0.0 {
        r = LOG_PI - M::log(sinpi(ax).abs()) - M::log(ax) - r;
    }
    if r.is_infinite() {
        Err(MathError::Range)
    } else {
        Ok(r)
    }
}

/// Why `fsum` has no value.
#[derive(Debug, PartialEq)]
enum FsumError {
    /// A partial sum of finite inputs overflowed.
    Overflow,
    /// Both infinities were among the inputs.
    InfMinusInf,
}

/// Shewchuk's exactly rounded sum. The running sum is kept exactly as a list of
/// non-overlapping partials, smallest magnitude first (each input is added to them
/// with two-sums, keeping the non-zero low parts); the partials are then added from
/// the largest down until the first inexact addition, and that sum is rounded once
/// more where the partials below it tip a tie (round-half-even across partials).
/// Infinities and NaNs are summed apart: the answer is their sum, and both infinities
/// together are an error; a finite input whose sum overflows is an error.
struct Fsum {
    partials: Vec<f64>,
    /// The sum of the infinite and NaN inputs (0.0 while there are none).
    special: f64,
    /// The sum of the infinite inputs alone: NaN once both signs are seen.
    infinities: f64,
}

impl Fsum {
    fn new() -> Fsum {
        Fsum {
            partials: Vec::new(),
            special: 0.0,
            infinities: 0.0,
        }
    }

    fn add(&mut self, v: f64) -> Result<(), FsumError> {
        let mut x = v;
        let mut kept = 0;
        for i in 0..self.partials.len() {
            let mut y = self.partials[i];
            if x.abs() < y.abs() {
                std::mem::swap(&mut x, &mut y);
            }
            let hi = x + y;
            let lo = y - (hi - x);
            if lo != 0.0 {
                self.partials[kept] = lo;
                kept += 1;
            }
            x = hi;
        }
        self.partials.truncate(kept);
        if x == 0.0 {
            return Ok(());
        }
        if x.is_finite() {
            self.partials.push(x);
            return Ok(());
        }
        if v.is_finite() {
            return Err(FsumError::Overflow);
        }
        if v.is_infinite() {
            self.infinities += v;
        }
        self.special += v;
        // The finite part no longer matters.
        self.partials.clear();
        Ok(())
    }

    fn total(&self) -> Result<f64, FsumError> {
        if self.special != 0.0 {
            return if self.infinities.is_nan() {
                Err(FsumError::InfMinusInf)
            } else {
                Ok(self.special)
            };
        }
        let p = &self.partials;
        let Some(mut n) = p.len().checked_sub(1) else {
            return Ok(0.0);
        };
        let mut hi = p[n];
        let mut lo = 0.0;
        // Add downwards while each addition is exact.
        while n > 0 {
            n -= 1;
            let (x, y) = (hi, p[n]);
            hi = x + y;
            lo = y - (hi - x);
            if lo != 0.0 {
                break;
            }
        }
        // hi + lo is exactly the sum of the partials added, |lo| at most half an ulp
        // of hi. At exactly half an ulp hi is a tie rounded to even; if the next
        // partial has lo's sign the true sum is past the tie, so hi moves one ulp
        // towards lo (hi + 2*lo, which is exact in that tie case only).
        if n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0)) {
            let y = lo * 2.0;
            let x = hi + y;
            if x - hi == y {
                hi = x;
            }
        }
        Ok(hi)
    }
}

/// What the exact-integer functions need of RustPython's int type (malachite's
/// BigInt, which rustpython-vm does not re-export, so it is reached generically).
trait Int:
    Sized
    + Clone
    + Ord
    + From<u64>
    + std::ops::Neg<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Sub<Output = Self>
    + for<'a> std::ops::Add<&'a Self, Output = Self>
    + for<'a> std::ops::Rem<&'a Self, Output = Self>
    + for<'a> std::ops::Div<&'a Self, Output = Self>
{
    fn to_u64(&self) -> Option<u64>;
    fn to_i64(&self) -> Option<i64>;
    fn is_negative(&self) -> bool {
        *self < Self::from(0)
    }
    fn is_zero(&self) -> bool {
        *self == Self::from(0)
    }
    fn abs(self) -> Self {
        if self.is_negative() {
            -self
        } else {
            self
        }
    }
}

impl<T> Int for T
where
    T: Sized
        + Clone
        + Ord
        + From<u64>
        + std::ops::Neg<Output = T>
        + std::ops::Mul<Output = T>
        + std::ops::Sub<Output = T>
        + for<'a> std::ops::Add<&'a T, Output = T>
        + for<'a> std::ops::Rem<&'a T, Output = T>
        + for<'a> std::ops::Div<&'a T, Output = T>,
    for<'a> u64: TryFrom<&'a T>,
    for<'a> i64: TryFrom<&'a T>,
{
    fn to_u64(&self) -> Option<u64> {
        u64::try_from(self).ok()
    }
    fn to_i64(&self) -> Option<i64> {
        i64::try_from(self).ok()
    }
}

fn gcd_u64(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The non-negative gcd (Euclid's; machine words once both fit).
fn int_gcd<T: Int>(a: T, b: T) -> T {
    let (mut a, mut b) = (a.abs(), b.abs());
    while !b.is_zero() {
        if let (Some(x), Some(y)) = (a.to_u64(), b.to_u64()) {
            return T::from(gcd_u64(x, y));
        }
        let r = a % &b;
        a = b;
        b = r;
    }
    a
}

/// The non-negative lcm; 0 when either is 0.
fn int_lcm<T: Int>(a: T, b: T) -> T {
    if a.is_zero() || b.is_zero() {
        return T::from(0);
    }
    let g = int_gcd(a.clone(), b.clone());
    (a.abs() / &g) * b.abs()
}

/// lo * (lo+1) * ... * (hi-1) for 1 <= lo <= hi: a product tree whose leaves pack as
/// many factors as fit into one machine word, so that big multiplications are few and
/// balanced.
fn range_product<T: Int>(lo: u64, hi: u64) -> T {
    if hi - lo <= 16 {
        let (mut out, mut word) = (T::from(1), 1u64);
        for i in lo..hi {
            match word.checked_mul(i) {
                Some(w) => word = w,
                None => {
                    out = out * T::from(word);
                    word = i;
                }
            }
        }
        return out * T::from(word);
    }
    let mid = lo + (hi - lo) / 2;
    range_product::<T>(lo, mid) * range_product::<T>(mid, hi)
}

/// (base + a) * (base + a + 1) * ... * (base + b - 1), as a product tree.
fn shifted_product<T: Int>(base: &T, a: u64, b: u64) -> T {
    if b - a <= 8 {
        let mut out = T::from(1);
        for i in a..b {
            out = out * (T::from(i) + base);
        }
        return out;
    }
    let mid = a + (b - a) / 2;
    shifted_product(base, a, mid) * shifted_product(base, mid, b)
}

/// n! for 0 <= n <= i64::MAX.
fn int_factorial<T: Int>(n: u64) -> T {
    range_product(1, n + 1)
}

/// n * (n-1) * ... * (n-k+1) for 0 <= k <= n, k <= i64::MAX.
fn int_perm<T: Int>(n: &T, k: u64) -> T {
    match n.to_u64() {
        Some(n) if n < u64::MAX => range_product(n - k + 1, n + 1),
        _ => {
            let base = n.clone() - T::from(k) + &T::from(1);
            shifted_product(&base, 0, k)
        }
    }
}
