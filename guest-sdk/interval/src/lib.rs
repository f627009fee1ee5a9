//! The interval guest: stpr-ir's interval evaluator ([`stpr_ir::interval`]) alone in a
//! small wasm module, so that box queries on predicate logic run inside wasmtime under
//! the same fuel, memory, deadline and stack limits as points do. The host never
//! evaluates predicate logic; it hands this module the IR bytes the Python guest
//! lowered (untrusted: decoded and validated here again) and then batches of boxes.
//!
//! ABI (all pointers into this module's memory):
//! * `stpr_alloc(len) -> ptr`: a buffer of `len` bytes for the host to write into.
//! * `stpr_interval_load(ptr, len) -> status`: decodes and validates the IR
//!   (0 ok, 1 not an IR module, 2 invalid IR). A later load replaces the module.
//! * `stpr_interval_boxes(boxes, n, out) -> answered`: reads `n` boxes of
//!   `BOX_F64S` f64s and writes one box verdict byte per box to `out`, in order, each
//!   as soon as it is known (so after a trap the bytes before it are answers).

#![allow(dead_code)] // the shared ABI file has items only the Python guest uses

use std::cell::RefCell;

use stpr_ir::interval::{BoxVerdict, Prepared};

include!("../../src/abi.rs");

thread_local! {
    static MODULE: RefCell<Option<Prepared>> = const { RefCell::new(None) };
}

#[no_mangle]
pub extern "C" fn stpr_alloc(len: u32) -> u32 {
    let buf = vec![0u8; len as usize].into_boxed_slice();
    Box::leak(buf).as_mut_ptr() as u32
}

/// # Safety
/// `ptr` must point at `len` bytes written by the host.
#[no_mangle]
pub unsafe extern "C" fn stpr_interval_load(ptr: u32, len: u32) -> i32 {
    let bytes = std::slice::from_raw_parts(ptr as *const u8, len as usize);
    let Ok(m) = stpr_ir::decode(bytes) else {
        return 1;
    };
    if stpr_ir::validate(&m, &stpr_ir::Limits::default()).is_err() {
        return 2;
    }
    // The predicate's constant prefix runs once, here, not once per box.
    MODULE.with(|slot| *slot.borrow_mut() = Some(Prepared::new(m)));
    0
}

/// # Safety
/// `boxes` must point at `n * BOX_F64S` f64s and `out` at `n` bytes.
#[no_mangle]
pub unsafe extern "C" fn stpr_interval_boxes(boxes: u32, n: u32, out: u32) -> u32 {
    let boxes = std::slice::from_raw_parts(boxes as *const f64, BOX_F64S * n as usize);
    let out = std::slice::from_raw_parts_mut(out as *mut u8, n as usize);
    MODULE.with(|slot| {
        let slot = slot.borrow();
        let Some(m) = slot.as_ref() else {
            return 0;
        };
        for (o, b) in out.iter_mut().zip(boxes.chunks_exact(BOX_F64S)) {
            let b = [b[0], b[1], b[2], b[3], b[4], b[5]];
            *o = match m.eval_bounds(b) {
                BoxVerdict::Allowed => BOX_ALLOWED,
                BoxVerdict::Forbidden => BOX_FORBIDDEN,
                BoxVerdict::Unknown => BOX_UNKNOWN,
            };
        }
        n
    })
}
