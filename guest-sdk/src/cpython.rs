//! Where RustPython and CPython 3.11 differ on what predicates do, the guest takes
//! CPython's side. Each patch replaces one type slot or builtin; the compiled tier's
//! model of Python (stpr-lower, stpr-ir) follows CPython, so these keep both tiers
//! giving CPython's verdicts.

use std::cell::Cell;
use std::sync::atomic::Ordering;

use malachite_bigint::BigInt;
use num_traits::{Signed, ToPrimitive};
use rustpython_vm::{
    builtins::{PyFloat, PyInt},
    function::FuncArgs,
    protocol::{PyNumber, PyNumberBinaryFunc, PyNumberTernaryFunc},
    AsObject, PyObject, PyObjectRef, PyResult, VirtualMachine,
};

pub(crate) fn install(vm: &VirtualMachine) -> PyResult<()> {
    install_float_pow(vm);
    install_int_to_float(vm);
    install_round(vm)?;
    // An exception raised in `__del__` goes to the unraisable hook, which RustPython
    // reaches by importing `sys` (refused by the import gate: the guest would trap) unless
    // the interpreter is finalizing, when it writes the report to stderr as CPython's
    // default hook does. Nothing else a predicate can reach reads this flag.
    vm.state.finalizing.store(true, Ordering::Release);
    Ok(())
}

// ---------- int to float ----------

/// The float nearest to `i`, as CPython rounds it (`None`: it overflows). RustPython's
/// conversion calls every int above `f64::MAX` an overflow; CPython rounds those less
/// than half an ulp above it down to `f64::MAX`.
pub(crate) fn int_to_f64(i: &BigInt) -> Option<f64> {
    if let Some(f) = i.to_f64().filter(|f| f.is_finite()) {
        return Some(f);
    }
    // f64::MAX + half an ulp is (2^54 - 1) * 2^970; a tie rounds to even, up to 2^1024.
    let top = (i.abs() >> 970u32).to_u64()?;
    (top < (1u64 << 54) - 1).then(|| f64::MAX.copysign(if i.is_negative() { -1.0 } else { 1.0 }))
}

/// [`int_to_f64`] with CPython's error.
pub(crate) fn int_to_float(i: &BigInt, vm: &VirtualMachine) -> PyResult<f64> {
    int_to_f64(i)
        .ok_or_else(|| vm.new_overflow_error("int too large to convert to float".to_owned()))
}

const FLOAT_OPS: usize = 14;

thread_local! {
    /// RustPython's float arithmetic slots, in the order [`install_int_to_float`] lists them.
    static FLOAT_OP: [Cell<Option<PyNumberBinaryFunc>>; FLOAT_OPS] =
        const { [const { Cell::new(None) }; FLOAT_OPS] };
    static INT_TRUE_DIVIDE: Cell<Option<PyNumberBinaryFunc>> = const { Cell::new(None) };
    static INT_POWER: Cell<Option<PyNumberTernaryFunc>> = const { Cell::new(None) };
}

/// `int.__float__`, float arithmetic with an int operand, `int / int` and
/// `int ** negative int` convert ints to floats as CPython does.
fn install_int_to_float(vm: &VirtualMachine) {
    let int = &vm.ctx.types.int_type.slots.as_number;
    int.float.store(Some(int_float));
    INT_TRUE_DIVIDE.set(int.true_divide.load());
    int.true_divide.store(Some(int_true_divide));
    INT_POWER.set(int.power.load());
    int.power.store(Some(int_power));

    let f = &vm.ctx.types.float_type.slots.as_number;
    let slots = [
        &f.add,
        &f.subtract,
        &f.multiply,
        &f.remainder,
        &f.divmod,
        &f.floor_divide,
        &f.true_divide,
        &f.right_add,
        &f.right_subtract,
        &f.right_multiply,
        &f.right_remainder,
        &f.right_divmod,
        &f.right_floor_divide,
        &f.right_true_divide,
    ];
    let wrappers: [PyNumberBinaryFunc; FLOAT_OPS] = [
        float_op::<0>,
        float_op::<1>,
        float_op::<2>,
        float_op::<3>,
        float_op::<4>,
        float_op::<5>,
        float_op::<6>,
        float_op::<7>,
        float_op::<8>,
        float_op::<9>,
        float_op::<10>,
        float_op::<11>,
        float_op::<12>,
        float_op::<13>,
    ];
    FLOAT_OP.with(|orig| {
        for ((slot, wrapper), o) in slots.into_iter().zip(wrappers).zip(orig) {
            o.set(slot.load());
            slot.store(Some(wrapper));
        }
    });
}

fn int_float(num: PyNumber<'_>, vm: &VirtualMachine) -> PyResult {
    let i = num
        .obj
        .downcast_ref::<PyInt>()
        .ok_or_else(|| vm.new_type_error("int.__float__ on a non-int".to_owned()))?;
    Ok(vm.ctx.new_float(int_to_float(i.as_bigint(), vm)?).into())
}

/// An int operand RustPython would refuse to convert but CPython rounds, as that float.
fn rounded_operand(o: &PyObject, vm: &VirtualMachine) -> Option<PyObjectRef> {
    let i = o.downcast_ref::<PyInt>()?.as_bigint();
    // Ints below 2^1023 always convert; only the largest need a second look.
    if i.bits() < 1024 {
        return None;
    }
    int_to_f64(i).map(|f| vm.ctx.new_float(f).into())
}

fn float_op<const K: usize>(a: &PyObject, b: &PyObject, vm: &VirtualMachine) -> PyResult {
    let Some(orig) = FLOAT_OP.with(|o| o[K].get()) else {
        return Ok(vm.ctx.not_implemented());
    };
    match (rounded_operand(a, vm), rounded_operand(b, vm)) {
        (None, None) => orig(a, b, vm),
        (ra, rb) => orig(ra.as_deref().unwrap_or(a), rb.as_deref().unwrap_or(b), vm),
    }
}

fn int_true_divide(a: &PyObject, b: &PyObject, vm: &VirtualMachine) -> PyResult {
    let Some(orig) = INT_TRUE_DIVIDE.get() else {
        return Ok(vm.ctx.not_implemented());
    };
    let r = orig(a, b, vm);
    let e = match &r {
        Ok(q) => return Ok(signed_zero_quotient(q, a, b, vm).unwrap_or_else(|| q.clone())),
        Err(e) => e,
    };
    if !e.fast_isinstance(vm.ctx.exceptions.overflow_error) {
        return r;
    }
    let (Some(x), Some(y)) = (a.downcast_ref::<PyInt>(), b.downcast_ref::<PyInt>()) else {
        return r;
    };
    // RustPython overflows on every quotient above f64::MAX; CPython rounds those below
    // f64::MAX + half an ulp, i.e. |x| < (2^54 - 1) * 2^970 * |y|, down to f64::MAX.
    let (x, y) = (x.as_bigint(), y.as_bigint());
    let bound = (BigInt::from((1u64 << 54) - 1) << 970u32) * y.abs();
    if x.abs() < bound {
        let negative = x.is_negative() != y.is_negative();
        return Ok(vm
            .ctx
            .new_float(if negative { -f64::MAX } else { f64::MAX })
            .into());
    }
    r
}

/// A zero quotient of two ints has the sign of the true quotient (CPython: `0 / -13` and
/// `1 / -10**400` are -0.0); RustPython gives 0.0. `None`: `q` is not such a zero.
fn signed_zero_quotient(
    q: &PyObjectRef,
    a: &PyObject,
    b: &PyObject,
    vm: &VirtualMachine,
) -> Option<PyObjectRef> {
    let (x, y) = (a.downcast_ref::<PyInt>()?, b.downcast_ref::<PyInt>()?);
    if q.downcast_ref::<PyFloat>()?.to_f64() != 0.0 {
        return None;
    }
    let negative = x.as_bigint().is_negative() != y.as_bigint().is_negative();
    Some(vm.ctx.new_float(if negative { -0.0 } else { 0.0 }).into())
}

/// `int ** negative int` is float `**` of the two converted (CPython's `long_pow`).
fn int_power(a: &PyObject, b: &PyObject, c: &PyObject, vm: &VirtualMachine) -> PyResult {
    if let (Some(x), Some(y), true) = (
        a.downcast_ref::<PyInt>(),
        b.downcast_ref::<PyInt>(),
        vm.is_none(c),
    ) {
        if y.as_bigint().is_negative() {
            let xf = vm.ctx.new_float(int_to_float(x.as_bigint(), vm)?);
            let yf = vm.ctx.new_float(int_to_float(y.as_bigint(), vm)?);
            return float_pow(xf.as_object(), yf.as_object(), c, vm);
        }
    }
    match INT_POWER.get() {
        Some(orig) => orig(a, b, c, vm),
        None => Ok(vm.ctx.not_implemented()),
    }
}

// ---------- round ----------

/// `round(float)` rounds half to even on the exact value. RustPython's takes any float
/// within an epsilon of a half for a half (`round(0.5000000000000001)` is 0 there, 1 in
/// CPython); other calls go to RustPython's own.
fn install_round(vm: &VirtualMachine) -> PyResult<()> {
    let builtins = vm.builtins.as_object();
    let original = builtins.get_attr("round", vm)?;
    let round = vm.new_function(
        "round",
        move |args: FuncArgs, vm: &VirtualMachine| -> PyResult {
            let plain = args.kwargs.is_empty()
                && match args.args.as_slice() {
                    [_] => true,
                    [_, n] => vm.is_none(n),
                    _ => false,
                };
            if plain {
                if let Some(f) = args.args[0].downcast_ref_if_exact::<PyFloat>(vm) {
                    let r = f.to_f64().round_ties_even();
                    // int(float) raises CPython's errors for NaN and the infinities.
                    return vm
                        .ctx
                        .types
                        .int_type
                        .as_object()
                        .call((vm.ctx.new_float(r),), vm);
                }
            }
            original.call(args, vm)
        },
    );
    builtins.set_attr("round", round, vm)
}

// ---------- float ** ----------

thread_local! {
    /// RustPython's own float `**`, kept for the complex-result case.
    static RUSTPYTHON_FLOAT_POW: Cell<Option<rustpython_vm::protocol::PyNumberTernaryFunc>> = const { Cell::new(None) };
}

/// Replaces float's `**` with CPython's `float_pow` over stpr_ir::mathlib::pow, the
/// compiled tier's pow: RustPython's own uses another pow and differs from CPython on
/// special values ((-inf) ** 0.5 is inf in CPython, an error in RustPython).
fn install_float_pow(vm: &VirtualMachine) {
    let slots = &vm.ctx.types.float_type.slots.as_number;
    RUSTPYTHON_FLOAT_POW.set(slots.power.load());
    slots.power.store(Some(float_pow));
    slots.right_power.store(Some(float_pow));
}

/// A float or an int as f64 (`None`: not a number `**` on floats handles).
fn pow_operand(o: &rustpython_vm::PyObject, vm: &VirtualMachine) -> PyResult<Option<f64>> {
    if let Some(f) = o.downcast_ref::<PyFloat>() {
        return Ok(Some(f.to_f64()));
    }
    if let Some(i) = o.downcast_ref::<PyInt>() {
        return int_to_float(i.as_bigint(), vm).map(Some);
    }
    Ok(None)
}

/// CPython 3.11's `float_pow`, case by case.
fn float_pow(
    a: &rustpython_vm::PyObject,
    b: &rustpython_vm::PyObject,
    c: &rustpython_vm::PyObject,
    vm: &VirtualMachine,
) -> PyResult {
    if !vm.is_none(c) {
        return Err(vm.new_type_error(
            "pow() 3rd argument not allowed unless all arguments are integers".to_owned(),
        ));
    }
    let (Some(iv), Some(iw)) = (pow_operand(a, vm)?, pow_operand(b, vm)?) else {
        return Ok(vm.ctx.not_implemented());
    };
    let odd = |w: f64| w.is_finite() && w.floor() == w && (w % 2.0).abs() == 1.0;
    let f = |v: f64| Ok(vm.ctx.new_float(v).into());
    if iw == 0.0 {
        return f(1.0);
    }
    if iv.is_nan() {
        return f(iv);
    }
    if iw.is_nan() {
        return f(if iv == 1.0 { 1.0 } else { iw });
    }
    if iw.is_infinite() {
        let av = iv.abs();
        return f(if av == 1.0 {
            1.0
        } else if (iw > 0.0) == (av > 1.0) {
            iw.abs()
        } else {
            0.0
        });
    }
    if iv.is_infinite() {
        return f(if iw > 0.0 {
            if odd(iw) {
                iv
            } else {
                iv.abs()
            }
        } else if odd(iw) {
            0.0f64.copysign(iv)
        } else {
            0.0
        });
    }
    if iv == 0.0 {
        if iw < 0.0 {
            return Err(
                vm.new_zero_division_error("0.0 cannot be raised to a negative power".to_owned())
            );
        }
        return f(if odd(iw) { iv } else { 0.0 });
    }
    let mut v = iv;
    let mut negate = false;
    if v < 0.0 {
        if iw != iw.floor() {
            // A complex result: RustPython's own code, as CPython hands it to complex.
            return match RUSTPYTHON_FLOAT_POW.get() {
                Some(orig) => orig(a, b, c, vm),
                None => Err(vm.new_value_error(
                    "negative number cannot be raised to a fractional power".to_owned(),
                )),
            };
        }
        v = -v;
        negate = odd(iw);
    }
    if v == 1.0 {
        return f(if negate { -1.0 } else { 1.0 });
    }
    let r = stpr_ir::mathlib::pow(v, iw);
    if r.is_infinite() {
        return Err(vm.new_overflow_error("(34, 'Numerical result out of range')".to_owned()));
    }
    f(if negate { -r } else { r })
}
