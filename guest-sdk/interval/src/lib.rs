//! The interval guest: the compiled tier's lowering ([`stpr_lower`]) and stpr-ir's
//! interval evaluator ([`stpr_ir::interval`]) in a small wasm module with no
//! interpreter in it, so that turning a predicate's source into IR and box queries on
//! that IR both run inside wasmtime under the same fuel, memory, deadline and stack
//! limits as points do. The host never parses predicate text and never evaluates
//! predicate logic; what it gets back from here is untrusted output, and the IR it
//! hands in for box queries is decoded and validated here again.
//!
//! The lowering parses with the same ruff parser, at the same pinned version and from
//! the same lock file, that RustPython compiles the source with in the Python guest, so
//! both tiers see the same program. Here, apart from the Python guest, it needs no
//! interpreter heap: a fresh interpreter instance would be a load's critical path.
//!
//! ABI (all pointers into this module's memory):
//! * `stpr_alloc(len) -> ptr`: a buffer of `len` bytes for the host to write into.
//! * `stpr_lower_ir(src, src_len, obj, obj_len) -> status`: parses the source and
//!   lowers it to stpr-ir. 0 = the message holds the encoded IR (it may exceed
//!   `MAX_MESSAGE`: the host reads it with its own cap and validates it as untrusted),
//!   1 = not compilable, the message is `"<line>:<reason>"` (at most `MAX_MESSAGE`
//!   bytes). Runs no Python.
//! * `stpr_msg_ptr()`, `stpr_msg_len()`: the message of the last `stpr_lower_ir`.
//! * `stpr_interval_load(ptr, len) -> status`: decodes and validates the IR
//!   (0 ok, 1 not an IR module, 2 invalid IR). A later load replaces the module.
//! * `stpr_interval_boxes(boxes, n, out) -> answered`: reads `n` boxes of
//!   `BOX_F64S` f64s and writes one box verdict byte per box to `out`, in order, each
//!   as soon as it is known (so after a trap the bytes before it are answers).

#![allow(dead_code)] // the shared ABI file has items only the Python guest uses

use std::cell::RefCell;

use stpr_ir::interval::{BoxVerdict, ErrorPoints, Prepared};

include!("../../src/abi.rs");

include!("../../src/message.rs");

thread_local! {
    static MODULE: RefCell<Option<Prepared>> = const { RefCell::new(None) };
}

/// # Safety
/// `src` and `obj` must point at `src_len` and `obj_len` bytes written by the host.
#[no_mangle]
pub unsafe extern "C" fn stpr_lower_ir(src: u32, src_len: u32, obj: u32, obj_len: u32) -> i32 {
    let src = std::slice::from_raw_parts(src as *const u8, src_len as usize);
    let obj = std::slice::from_raw_parts(obj as *const u8, obj_len as usize);
    let (Ok(src), Ok(obj)) = (std::str::from_utf8(src), std::str::from_utf8(obj)) else {
        set_message("0:the predicate source is not valid UTF-8");
        return 1;
    };
    // numpy on: the interpreted tier has the same small numpy (the Python guest's numpy.py).
    match stpr_lower::lower_source(src, obj, &stpr_lower::Options::default()) {
        Ok(module) => {
            set_message_bytes(stpr_ir::encode(&module));
            0
        }
        Err(e) => {
            // A reason can quote a name of any length: set_message cuts its middle.
            set_message(&format!("{}:{}", e.line, e.reason));
            1
        }
    }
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
        let each = boxes
            .chunks_exact(BOX_F64S)
            .map(|b| [b[0], b[1], b[2], b[3], b[4], b[5]]);
        for (o, v) in out.iter_mut().zip(m.verdicts(each, ErrorPoints::Forbidden)) {
            *o = match v {
                BoxVerdict::Allowed => BOX_ALLOWED,
                BoxVerdict::Forbidden => BOX_FORBIDDEN,
                BoxVerdict::Unknown => BOX_UNKNOWN,
            };
        }
        n
    })
}
