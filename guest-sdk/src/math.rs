//! The `math` module predicates may import.
//!
//! Hand-written over stpr_ir::mathlib (the compiled tier's math, so both tiers give
//! the same bits; `libm` for the few functions the compiled tier never calls) instead of taken from rustpython-stdlib: that crate
//! brings dozens of modules (and C libraries) a predicate must never see, and their
//! code stays in the module even when they are not registered.
//! Errors follow CPython: a domain error is `ValueError("math domain error")`,
//! an overflow is `OverflowError("math range error")`.

pub(crate) use math::module_def;

#[rustpython_vm::pymodule]
mod math {
    use rustpython_vm::{
        function::{ArgIntoFloat, FuncArgs, OptionalArg, PosArgs},
        AsObject, PyObjectRef, PyResult, TryFromObject, VirtualMachine,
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

    fn domain(vm: &VirtualMachine) -> rustpython_vm::builtins::PyBaseExceptionRef {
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
    #[pyfunction]
    fn fsum(values: Vec<ArgIntoFloat>) -> f64 {
        // Neumaier summation: much closer to CPython's exact fsum than a plain sum.
        let (mut s, mut c) = (0.0_f64, 0.0_f64);
        for v in values {
            let v = v.into_float();
            let t = s + v;
            c += if s.abs() >= v.abs() {
                (s - t) + v
            } else {
                (v - t) + s
            };
            s = t;
        }
        s + c
    }
}
