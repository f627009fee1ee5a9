//! The `numpy` module predicates may import: a small one (`numpy.py`, run once when
//! the interpreter is built, so the pre-initialised snapshot holds it) over the raw
//! IEEE functions of `_stpr_np` below. numpy's float64 never raises where Python's
//! float would (division by zero, a domain or range error): these functions are
//! stpr_ir::mathlib's, the compiled tier's math, without `math`'s checks.

use rustpython_vm::{compiler::Mode, scope::Scope, AsObject, PyResult, VirtualMachine};

pub(crate) use stpr_np::module_def;

/// The Python half, compiled into the guest.
const NUMPY_PY: &str = include_str!("numpy.py");

#[rustpython_vm::pymodule(name = "_stpr_np")]
mod stpr_np {
    use rustpython_vm::function::ArgIntoFloat;
    use stpr_ir::mathlib as M;

    #[pyfunction]
    fn divide(a: ArgIntoFloat, b: ArgIntoFloat) -> f64 {
        a.into_float() / b.into_float()
    }
    #[pyfunction]
    fn power(a: ArgIntoFloat, b: ArgIntoFloat) -> f64 {
        M::pow(a.into_float(), b.into_float())
    }
    #[pyfunction]
    fn sqrt(x: ArgIntoFloat) -> f64 {
        x.into_float().sqrt()
    }
    #[pyfunction]
    fn fabs(x: ArgIntoFloat) -> f64 {
        x.into_float().abs()
    }
    #[pyfunction]
    fn exp(x: ArgIntoFloat) -> f64 {
        M::exp(x.into_float())
    }
    #[pyfunction]
    fn log(x: ArgIntoFloat) -> f64 {
        M::log(x.into_float())
    }
    #[pyfunction]
    fn log2(x: ArgIntoFloat) -> f64 {
        M::log2(x.into_float())
    }
    #[pyfunction]
    fn log10(x: ArgIntoFloat) -> f64 {
        M::log10(x.into_float())
    }
    #[pyfunction]
    fn sin(x: ArgIntoFloat) -> f64 {
        M::sin(x.into_float())
    }
    #[pyfunction]
    fn cos(x: ArgIntoFloat) -> f64 {
        M::cos(x.into_float())
    }
    #[pyfunction]
    fn tan(x: ArgIntoFloat) -> f64 {
        M::tan(x.into_float())
    }
    #[pyfunction]
    fn asin(x: ArgIntoFloat) -> f64 {
        M::asin(x.into_float())
    }
    #[pyfunction]
    fn acos(x: ArgIntoFloat) -> f64 {
        M::acos(x.into_float())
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
    fn hypot(a: ArgIntoFloat, b: ArgIntoFloat) -> f64 {
        M::hypot(a.into_float(), b.into_float())
    }
}

/// Runs `numpy.py` and puts `numpy` and `numpy.linalg` in `sys.modules`, before the
/// import gate closes (the gate then lets predicates import them by name only).
pub(crate) fn install(vm: &VirtualMachine) -> PyResult<()> {
    let dict = vm.ctx.new_dict();
    dict.set_item("__name__", vm.ctx.new_str("numpy").into(), vm)?;
    let code = vm
        .compile(NUMPY_PY, Mode::Exec, "<stpr numpy>".to_owned())
        .map_err(|e| e.into_pyexception(vm, Some(NUMPY_PY)))?;
    vm.run_code_obj(code, Scope::with_builtins(None, dict.clone(), vm))?;

    let linalg_dict = vm.ctx.new_dict();
    linalg_dict.set_item("__name__", vm.ctx.new_str("numpy.linalg").into(), vm)?;
    linalg_dict.set_item("norm", dict.get_item("_norm", vm)?, vm)?;
    let linalg = vm.new_module("numpy.linalg", linalg_dict, None);
    dict.set_item("linalg", linalg.clone().into(), vm)?;
    let numpy = vm.new_module("numpy", dict, None);
    let modules = vm.sys_module.as_object().get_attr("modules", vm)?;
    modules.set_item("numpy", numpy.into(), vm)?;
    modules.set_item("numpy.linalg", linalg.into(), vm)?;
    Ok(())
}
