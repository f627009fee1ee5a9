//! stpr's wasm guest: RustPython with a six-function ABI for constraint predicates.
//!
//! The host (stpr-runtime) gives this module no capability at all: every WASI call it
//! makes lands in a host stub (fixed clock, fixed "random" bytes, no files, capped
//! output). What this file adds on top is clarity and determinism, not the security
//! wall: imports outside [`ALLOWED_IMPORTS`] fail with an `ImportError` that says what is
//! allowed, `open` fails with a message that says why, and hashing uses a fixed seed.
//!
//! # ABI (all integers are i32/u32, all pointers are offsets in this module's memory)
//! * `stpr_init()`: build the interpreter. Called once by the pre-initialiser (wizer),
//!   so instances start with it done; the other calls run it lazily otherwise.
//! * `stpr_alloc(len) -> ptr`: a buffer the host writes into (freed with the instance).
//! * `stpr_load(src, src_len, obj, obj_len) -> status`: compile and run the predicate
//!   source; find `is_in_constraints_<obj>` (or the only `is_in_constraints_*` when
//!   `obj_len == 0`) and `get_bounding_box_<obj>` if present. 0 = ok, 1 = error.
//!   On success the message buffer holds `"<predicate name>\n<bbox name or empty>"`.
//! * `stpr_bbox(out) -> status`: 0 = no bounding-box function, 1 = six f64 written at
//!   `out` (xmin, xmax, ymin, ymax, zmin, zmax), 2 = error.
//! * `stpr_eval(points, n, out) -> errors`: `points` holds `n` (x, y, z) f64 triples;
//!   one verdict byte per point is written to `out` (the `CODE_*` constants). Before point `i`
//!   the guest calls the host import `stpr.point(i)`, and `stpr.point(n)` after the
//!   last: the host meters fuel per point there and learns how far a batch got.
//!   Returns the number of error verdicts; the first one's message is kept.
//! * `stpr_msg_ptr()`, `stpr_msg_len()`: the message of the last call.
//! * `stpr_abi()`: puts the verdict codes and allowed imports this guest was built with
//!   in the message, so the host can check they match its own copy.
//!
//! The compiled tier's lowering is not here but in the interval guest
//! (guest-sdk/interval), which has the same parser and no interpreter heap to touch.
//!
//! # Limits seen from inside
//! A limit the predicate could catch as an exception must still end its point as an
//! error: a `RecursionError` or `MemoryError` raised during a point (seen by a native
//! `sys.monitoring` RAISE callback, which costs nothing until something is raised)
//! turns that point's verdict into a limit code even if the predicate caught it and
//! returned `False`. A predicate that switches the monitor off gets no more `Allowed`.

mod abi;
mod coding;
mod constfold;
mod cpython;
mod math;
mod numpy;

use std::cell::Cell;

use std::cell::RefCell;

use rustpython_vm::{
    builtins::{PyBaseExceptionRef, PyFloat, PyInt},
    compiler::Mode,
    function::FuncArgs,
    scope::Scope,
    AsObject, Interpreter, PyObjectRef, PyResult, Settings, VirtualMachine,
};

pub use abi::*;

include!("message.rs");

/// The `sys.monitoring` tool id the guest's limit monitor uses (5 is CPython's
/// "optimizer" slot; predicates have no business with any of them).
const MONITOR_TOOL: usize = 5;
/// `sys.monitoring.events.RAISE`.
const RAISE_EVENT: usize = 11;
/// Longest predicate or bounding-box function name accepted.
const MAX_NAME: usize = 512;

#[link(wasm_import_module = "stpr")]
extern "C" {
    /// Host hook before point `i` (and once with `i == n` after the batch).
    #[link_name = "point"]
    fn host_point(i: u32);
}

struct Loaded {
    predicate: PyObjectRef,
    bbox: Option<PyObjectRef>,
}

struct Guest {
    interp: Interpreter,
    loaded: Option<Loaded>,
}

thread_local! {
    static GUEST: RefCell<Option<Guest>> = const { RefCell::new(None) };
    /// The limit code of the first RecursionError/MemoryError raised since the last
    /// reset (0 = none): set by the monitor callback, read after each point.
    static LIMIT_HIT: Cell<u8> = const { Cell::new(0) };
    /// The monitor callback, to check that it is still the registered one.
    static MONITOR: RefCell<Option<PyObjectRef>> = const { RefCell::new(None) };
}

fn build_interpreter() -> Interpreter {
    let mut settings = Settings::default();
    // A fixed hash seed: the same predicate must give the same answers on every instance.
    settings.hash_seed = Some(0);
    settings.isolated = true;
    settings.ignore_environment = true;
    settings.import_site = false;
    settings.user_site_directory = false;
    settings.write_bytecode = false;
    settings.path_list.clear();
    let interp = Interpreter::builder(settings)
        .add_native_module(math::module_def(&rustpython_vm::Context::genesis()))
        .add_native_module(numpy::module_def(&rustpython_vm::Context::genesis()))
        .build();
    interp.enter(|vm| {
        if let Err(exc) = lock_down(vm) {
            // An interpreter that is not locked down must never be snapshotted or used:
            // abort (a trap for the host), after leaving the reason on stderr.
            let text = format_exception(vm, &exc);
            set_message(&text);
            eprintln!("stpr guest: locking down the interpreter failed: {text}");
            std::process::abort();
        }
    });
    interp
}

/// Narrows what Python code can name. The host's stubs are the wall; this makes the
/// failures clear (an ImportError that lists what is allowed) instead of odd.
fn lock_down(vm: &VirtualMachine) -> PyResult<()> {
    let builtins = vm.builtins.as_object();
    let original_import = builtins.get_attr("__import__", vm)?;
    numpy::install(vm)?;
    // Import the allowed modules now, while the import system is whole.
    for name in ALLOWED_IMPORTS {
        original_import.call((vm.ctx.new_str(*name),), vm)?;
    }
    let gate = vm.new_function("__import__", move |args: FuncArgs, vm: &VirtualMachine| {
        let name: String = args
            .args
            .first()
            .and_then(|a| a.downcast_ref::<rustpython_vm::builtins::PyStr>())
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let level = args
            .kwargs
            .get("level")
            .or(args.args.get(4))
            .and_then(|l| l.downcast_ref::<PyInt>())
            .and_then(|l| l.as_bigint().try_into().ok())
            .unwrap_or(0i64);
        let top = name.split('.').next().unwrap_or("");
        if level != 0 || !ALLOWED_IMPORTS.contains(&top) {
            let shown = if level != 0 { format!("{}{}", ".".repeat(level.max(0) as usize), name) } else { name.clone() };
            return Err(vm.new_import_error(
                format!(
                    "import of '{shown}' is not allowed in a constraint predicate; allowed modules: {}",
                    ALLOWED_IMPORTS.join(", ")
                ),
                vm.ctx.new_str(name.as_str()),
            ));
        }
        original_import.call(args, vm)
    });
    builtins.set_attr("__import__", gate, vm)?;

    let no_files = vm.new_function("open", |_args: FuncArgs, vm: &VirtualMachine| -> PyResult {
        Err(vm.new_exception_msg(
            vm.ctx.exceptions.permission_error.to_owned(),
            "open() is not available to constraint predicates: they have no file access".into(),
        ))
    });
    builtins.set_attr("open", no_files, vm)?;
    cpython::install(vm)?;

    // Empty the import system's search lists too, so that a predicate that digs up the
    // original __import__ still finds nothing new to load.
    let sys = vm.sys_module.as_object();
    sys.set_attr("meta_path", vm.ctx.new_list(vec![]), vm)?;
    sys.set_attr("path_hooks", vm.ctx.new_list(vec![]), vm)?;
    sys.set_attr("path", vm.ctx.new_list(vec![]), vm)?;
    install_monitor(vm)
}

/// Registers the RAISE callback that notes limits hit inside a point (see the crate
/// docs). Native, so it runs no Python and cannot itself recurse.
fn install_monitor(vm: &VirtualMachine) -> PyResult<()> {
    let monitoring = vm.sys_module.as_object().get_attr("monitoring", vm)?;
    let tool = vm.ctx.new_int(MONITOR_TOOL);
    let event = vm.ctx.new_int(1u32 << RAISE_EVENT);
    monitoring
        .get_attr("use_tool_id", vm)?
        .call((tool.clone(), vm.ctx.new_str("stpr-limits")), vm)?;
    let callback = vm.new_function(
        "stpr_limit_monitor",
        |args: FuncArgs, vm: &VirtualMachine| -> PyResult {
            // RAISE callbacks get (code, offset, exception).
            if let Some(exc) = args.args.get(2) {
                let code = if exc.fast_isinstance(vm.ctx.exceptions.recursion_error) {
                    CODE_RECURSION_LIMIT
                } else if exc.fast_isinstance(vm.ctx.exceptions.memory_error) {
                    CODE_MEMORY_ERROR
                } else {
                    0
                };
                if code != 0 && LIMIT_HIT.get() == 0 {
                    LIMIT_HIT.set(code);
                }
            }
            Ok(vm.ctx.none())
        },
    );
    let callback: PyObjectRef = callback.into();
    monitoring
        .get_attr("register_callback", vm)?
        .call((tool.clone(), event.clone(), callback.clone()), vm)?;
    monitoring
        .get_attr("set_events", vm)?
        .call((tool, event), vm)?;
    MONITOR.with(|m| *m.borrow_mut() = Some(callback));
    if !monitor_intact(vm) {
        return Err(vm.new_runtime_error("the limit monitor did not register".to_owned()));
    }
    Ok(())
}

/// True while the monitor is the only thing watching: ours is the RAISE callback,
/// no other tool has events, and no trace or profile function runs (those suppress
/// monitoring callbacks while they run, so code inside them would go unseen).
fn monitor_intact(vm: &VirtualMachine) -> bool {
    if !vm.is_none(&vm.trace_func.borrow()) || !vm.is_none(&vm.profile_func.borrow()) {
        return false;
    }
    let state = vm.state.monitoring.lock();
    let events_ok = state.global_events.iter().enumerate().all(|(tool, &ev)| {
        ev == if tool == MONITOR_TOOL {
            1 << RAISE_EVENT
        } else {
            0
        }
    });
    if !events_ok || !state.local_events.is_empty() || !state.disabled.is_empty() {
        return false;
    }
    let registered = state.callbacks.get(&(MONITOR_TOOL, RAISE_EVENT)).cloned();
    drop(state);
    MONITOR.with(|m| match (&*m.borrow(), registered) {
        (Some(ours), Some(theirs)) => ours.is(&theirs),
        _ => false,
    })
}

fn limit_text(code: u8) -> &'static str {
    match code {
        CODE_RECURSION_LIMIT => "hit the recursion limit (a RecursionError was raised; caught or not, the answer is not trusted)",
        CODE_MEMORY_ERROR => "hit the memory limit (a MemoryError was raised; caught or not, the answer is not trusted)",
        _ => "switched off the sandbox's exception monitor (sys.monitoring, settrace or setprofile), so limits could go unseen",
    }
}

fn format_exception(vm: &VirtualMachine, exc: &PyBaseExceptionRef) -> String {
    let mut s = String::new();
    if vm.write_exception(&mut s, exc).is_err() || s.is_empty() {
        s = format!("{} (could not format the traceback)", exc.class().name());
    }
    s.trim_end().to_owned()
}

fn with_guest<R>(f: impl FnOnce(&mut Guest) -> R) -> R {
    GUEST.with(|g| {
        let mut g = g.borrow_mut();
        let guest = g.get_or_insert_with(|| Guest {
            interp: build_interpreter(),
            loaded: None,
        });
        f(guest)
    })
}

#[no_mangle]
pub extern "C" fn stpr_init() {
    with_guest(|_| ());
}

/// Describes this build's ABI constants for the host's consistency test.
#[no_mangle]
pub extern "C" fn stpr_abi() {
    let codes: Vec<String> = ALL_CODES.iter().map(|c| c.to_string()).collect();
    set_message(&format!(
        "codes {}\nimports {}\nmax_message {MAX_MESSAGE}",
        codes.join(","),
        ALLOWED_IMPORTS.join(",")
    ));
}

/// # Safety
/// `src` and `obj` must point at `src_len` and `obj_len` bytes written by the host.
#[no_mangle]
pub unsafe extern "C" fn stpr_load(src: u32, src_len: u32, obj: u32, obj_len: u32) -> i32 {
    let src = std::slice::from_raw_parts(src as *const u8, src_len as usize);
    let obj = std::slice::from_raw_parts(obj as *const u8, obj_len as usize);
    let (Ok(src), Ok(obj)) = (std::str::from_utf8(src), std::str::from_utf8(obj)) else {
        set_message("the predicate source is not valid UTF-8");
        return 1;
    };
    with_guest(|g| {
        LIMIT_HIT.set(0);
        let result = g.interp.enter(|vm| {
            let loaded = load(vm, src, obj)?;
            // The module body's answers (constants, tables) must not rest on a caught
            // limit either.
            let hit = LIMIT_HIT.replace(0);
            if hit != 0 {
                return Err(format!("the module body {}", limit_text(hit)));
            }
            if !monitor_intact(vm) {
                return Err(format!(
                    "the module body {}",
                    limit_text(CODE_MONITOR_REMOVED)
                ));
            }
            Ok(loaded)
        });
        match result {
            Ok((loaded, text)) => {
                g.loaded = Some(loaded);
                set_message(&text);
                0
            }
            Err(text) => {
                set_message(&text);
                1
            }
        }
    })
}


fn load(vm: &VirtualMachine, src: &str, obj: &str) -> Result<(Loaded, String), String> {
    coding::check_declared_encoding(src)?;
    if obj.chars().any(is_unsafe_char) {
        return Err(format!(
            "the object name {:?} contains a control character",
            obj.escape_debug().to_string()
        ));
    }
    let folded = constfold::fold_constants(vm, src);
    let compile = |text: &str| vm.compile(text, Mode::Exec, "<predicate>".to_owned());
    let code = compile(folded.as_deref().unwrap_or(src)).map_err(|err| {
        // The error as the source was written (folding changes no syntax).
        let err = match folded {
            Some(_) => compile(src).err().unwrap_or(err),
            None => err,
        };
        format_exception(vm, &err.into_pyexception(vm, Some(src)))
    })?;
    let scope: Scope = vm.new_scope_with_builtins();
    scope
        .globals
        .set_item("__name__", vm.ctx.new_str("predicate").into(), vm)
        .map_err(|e| format_exception(vm, &e))?;
    vm.run_code_obj(code, scope.clone())
        .map_err(|e| format!("running the module failed:\n{}", format_exception(vm, &e)))?;

    let mut predicates: Vec<(String, PyObjectRef)> = Vec::new();
    let mut boxes: Vec<(String, PyObjectRef)> = Vec::new();
    for (key, value) in &scope.globals {
        let Some(name) = key.downcast_ref::<rustpython_vm::builtins::PyStr>() else {
            continue;
        };
        let name = name.to_string_lossy().into_owned();
        if name.starts_with(PREDICATE_PREFIX) && value.is_callable() {
            predicates.push((name, value));
        } else if name.starts_with(BBOX_PREFIX) && value.is_callable() {
            boxes.push((name, value));
        }
    }
    // Names go into a line-based reply and onto terminals: a newline in one would
    // shift the reply's fields (a spoofed function name), an ESC would drive the
    // terminal. Python identifiers never contain them; only globals() tricks do.
    if let Some((bad, _)) = predicates
        .iter()
        .chain(boxes.iter())
        .find(|(n, _)| n.chars().any(is_unsafe_char))
    {
        return Err(format!(
            "a predicate or bounding-box function name contains a control character: \"{}\"",
            truncate_middle(&bad.escape_debug().to_string(), 200)
        ));
    }
    // The reply must fit its message buffer uncut.
    if let Some((bad, _)) = predicates
        .iter()
        .chain(boxes.iter())
        .find(|(n, _)| n.len() > MAX_NAME)
    {
        return Err(format!(
            "a predicate or bounding-box function name is over {MAX_NAME} bytes: {}",
            truncate_middle(bad, 120)
        ));
    }
    predicates.sort_by(|a, b| a.0.cmp(&b.0));
    let names = || {
        predicates
            .iter()
            .map(|p| p.0.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (pred_name, predicate) = if obj.is_empty() {
        match predicates.len() {
            0 => {
                return Err(format!(
                    "no function named {PREDICATE_PREFIX}<object>(x, y, z) is defined"
                ))
            }
            1 => predicates[0].clone(),
            _ => {
                return Err(format!(
                    "several predicate functions are defined ({}); name the object to use one",
                    names()
                ))
            }
        }
    } else {
        let want = format!("{PREDICATE_PREFIX}{obj}");
        match predicates.iter().find(|p| p.0 == want) {
            Some(p) => p.clone(),
            None if predicates.is_empty() => {
                return Err(format!("no function named {want}(x, y, z) is defined"))
            }
            None => {
                return Err(format!(
                    "no function named {want}(x, y, z) is defined (found: {})",
                    names()
                ))
            }
        }
    };
    let object = &pred_name[PREDICATE_PREFIX.len()..];
    let bbox_name = format!("{BBOX_PREFIX}{object}");
    let bbox = boxes.into_iter().find(|b| b.0 == bbox_name).map(|b| b.1);
    let text = format!(
        "{pred_name}\n{}",
        if bbox.is_some() {
            bbox_name.as_str()
        } else {
            ""
        }
    );
    Ok((Loaded { predicate, bbox }, text))
}

/// # Safety
/// `out` must point at 48 writable bytes.
#[no_mangle]
pub unsafe extern "C" fn stpr_bbox(out: u32) -> i32 {
    with_guest(|g| {
        let Some(loaded) = &g.loaded else {
            set_message("no predicate is loaded");
            return 2;
        };
        let Some(bbox) = loaded.bbox.clone() else {
            return 0;
        };
        match g.interp.enter(|vm| read_bbox(vm, &bbox)) {
            Ok(values) => {
                let out = std::slice::from_raw_parts_mut(out as *mut f64, 6);
                out.copy_from_slice(&values);
                1
            }
            Err(text) => {
                set_message(&text);
                2
            }
        }
    })
}

fn read_bbox(vm: &VirtualMachine, func: &PyObjectRef) -> Result<[f64; 6], String> {
    let value = func.call((), vm).map_err(|e| format_exception(vm, &e))?;
    let items: Vec<PyObjectRef> =
        if let Some(t) = value.downcast_ref::<rustpython_vm::builtins::PyTuple>() {
            t.as_slice().to_vec()
        } else if let Some(l) = value.downcast_ref::<rustpython_vm::builtins::PyList>() {
            l.borrow_vec().to_vec()
        } else {
            return Err(format!(
                "the bounding box must be a tuple (xmin, xmax, ymin, ymax, zmin, zmax), got {}",
                value.class().name()
            ));
        };
    if items.len() != 6 {
        return Err(format!(
            "the bounding box must have 6 numbers (xmin, xmax, ymin, ymax, zmin, zmax), got {}",
            items.len()
        ));
    }
    let mut out = [0.0; 6];
    const NAMES: [&str; 6] = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"];
    for (i, item) in items.iter().enumerate() {
        let v = if item.class().is(vm.ctx.types.bool_type) {
            None
        } else if let Some(f) = item.downcast_ref::<PyFloat>() {
            Some(f.to_f64())
        } else if let Some(n) = item.downcast_ref::<PyInt>() {
            n.try_to_primitive::<i64>(vm).ok().map(|n| n as f64)
        } else {
            None
        };
        match v {
            Some(v) if v.is_finite() => out[i] = v,
            _ => {
                return Err(format!(
                    "bounding box {} must be a finite int or float, got {}",
                    NAMES[i],
                    item.class().name()
                ))
            }
        }
    }
    for axis in 0..3 {
        let (lo, hi) = (out[2 * axis], out[2 * axis + 1]);
        if lo > hi {
            return Err(format!(
                "bounding box {} = {} is above {} = {}",
                NAMES[2 * axis],
                lo,
                NAMES[2 * axis + 1],
                hi
            ));
        }
        // Finite ends can still have an infinite span (-1e308 .. 1e308), which breaks
        // every sampler that draws lo + u * (hi - lo).
        if !(hi - lo).is_finite() {
            return Err(format!(
                "bounding box {} - {} = {} - {} overflows: the span must be finite",
                NAMES[2 * axis + 1],
                NAMES[2 * axis],
                hi,
                lo
            ));
        }
    }
    Ok(out)
}

/// # Safety
/// `points` must hold `3 * n` f64 values and `out` `n` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn stpr_eval(points: u32, n: u32, out: u32) -> u32 {
    let points = std::slice::from_raw_parts(points as *const f64, 3 * n as usize);
    let out = std::slice::from_raw_parts_mut(out as *mut u8, n as usize);
    with_guest(|g| {
        let Some(loaded) = &g.loaded else {
            set_message("no predicate is loaded");
            return n;
        };
        let predicate = loaded.predicate.clone();
        g.interp.enter(|vm| {
            let mut errors = 0u32;
            let mut first_error: Option<String> = None;
            for i in 0..n as usize {
                host_point(i as u32);
                let (x, y, z) = (points[3 * i], points[3 * i + 1], points[3 * i + 2]);
                LIMIT_HIT.set(0);
                let (mut verdict, mut message) = judge(vm, &predicate, x, y, z);
                let hit = LIMIT_HIT.replace(0);
                if hit != 0 {
                    let detail = message.map(|m| format!(": {m}")).unwrap_or_default();
                    message = Some(format!("{}{detail}", limit_text(hit)));
                    verdict = hit;
                } else if verdict == CODE_ALLOWED && !monitor_intact(vm) {
                    // Only an Allowed answer needs the monitor: every other is fail-safe.
                    message = Some(limit_text(CODE_MONITOR_REMOVED).to_owned());
                    verdict = CODE_MONITOR_REMOVED;
                }
                out[i] = verdict;
                if let Some(m) = message {
                    errors += 1;
                    if first_error.is_none() {
                        first_error = Some(format!("point {i} ({x}, {y}, {z}): {m}"));
                    }
                }
            }
            host_point(n);
            set_message(first_error.as_deref().unwrap_or(""));
            errors
        })
    })
}

fn judge(
    vm: &VirtualMachine,
    predicate: &PyObjectRef,
    x: f64,
    y: f64,
    z: f64,
) -> (u8, Option<String>) {
    match predicate.call((x, y, z), vm) {
        // Only the two singletons count: 1, "yes", None, numpy-style objects, and any
        // bool-typed object that is not `True` or `False` itself are errors.
        Ok(v) if v.is(&vm.ctx.true_value) => (CODE_FORBIDDEN, None),
        Ok(v) if v.is(&vm.ctx.false_value) => (CODE_ALLOWED, None),
        Ok(v) if v.class().is(vm.ctx.types.bool_type) => (
            CODE_NOT_BOOL,
            Some("returned a bool object that is neither the True nor the False singleton, not bool (True = forbidden, False = allowed)".to_owned()),
        ),
        Ok(v) => {
            let class = v.class();
            let type_name = class.name().to_string();
            // Only the repr of plain builtin values: a user class's __repr__ is more code.
            let simple = [
                vm.ctx.types.int_type,
                vm.ctx.types.float_type,
                vm.ctx.types.str_type,
                vm.ctx.types.none_type,
            ]
            .iter()
            .any(|t| class.is(*t));
            let shown = if simple {
                v.repr(vm)
                    .map(|r| truncate_middle(&r.to_string_lossy(), 80))
                    .unwrap_or_default()
            } else {
                String::new()
            };
            (
                CODE_NOT_BOOL,
                Some(
                    format!(
                    "returned {type_name} {shown}, not bool (True = forbidden, False = allowed)"
                )
                    .replace("  ", " "),
                ),
            )
        }
        Err(exc) => (CODE_RAISED, Some(format_exception(vm, &exc))),
    }
}
