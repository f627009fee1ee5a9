//! Pre-initialisation of the guest: build the interpreter once, snapshot the module.
//!
//! RustPython's start-up costs ~10 ms and ~100 M fuel per instance. wasmtime-wizer runs
//! the guest's `stpr_init` once and rewrites the module with the resulting memory and
//! globals as its initial state, so every fresh predicate instance starts with a ready
//! interpreter. The init run uses the same stub imports as real predicates, so the
//! snapshot holds no host state (fixed clock, fixed random bytes).

use std::future::Future;
use std::pin::pin;
use std::task::{Context as TaskContext, Poll, Waker};

use wasmtime::error::Context as _;
use wasmtime::{Config, Engine, Error, Instance, Linker, Module, OptLevel, Result, Store, Val};
use wasmtime_wizer::{InstanceState, SnapshotVal, Wizer};

use crate::host::{define_imports, HostState};

pub(crate) fn preinitialize(wasm: &[u8]) -> Result<Vec<u8>> {
    let mut wizer = Wizer::new();
    wizer.init_func("stpr_init");
    let (cx, instrumented) = wizer
        .instrument(wasm)
        .context("instrumenting the guest for pre-initialisation")?;

    // A throw-away engine: unoptimised code compiles several times faster and runs once.
    let mut config = Config::new();
    config.cranelift_opt_level(OptLevel::None);
    let engine = Engine::new(&config)?;
    let module = Module::new(&engine, &instrumented)?;
    let mut linker = Linker::new(&engine);
    define_imports(&mut linker, &module)?;
    let mut store = Store::new(&engine, HostState::new(u64::MAX, 64 << 10));
    let instance = linker.instantiate(&mut store, &module)?;
    instance
        .get_typed_func::<(), ()>(&mut store, "stpr_init")?
        .call(&mut store, ())
        .context("running the guest's stpr_init")?;
    if !store.data().output.is_empty() {
        let text = String::from_utf8_lossy(&store.data().output).into_owned();
        return Err(Error::msg(format!(
            "the guest's init printed output (an error?): {text}"
        )));
    }
    // The guest leaves an empty message after a good init; anything else (a failed
    // lock-down) must not be snapshotted into every future instance.
    let msg_len = instance
        .get_typed_func::<(), u32>(&mut store, "stpr_msg_len")?
        .call(&mut store, ())?;
    if msg_len != 0 {
        return Err(Error::msg(format!(
            "the guest's init left a {msg_len}-byte message (a failed lock-down?): not snapshotted"
        )));
    }
    let mut state = Snapshotting {
        store: &mut store,
        instance,
    };
    let snapshot = block_on(wizer.snapshot(&cx, &mut state))?;
    Ok(snapshot)
}

struct Snapshotting<'a> {
    store: &'a mut Store<HostState>,
    instance: Instance,
}

impl InstanceState for Snapshotting<'_> {
    fn global_get(
        &mut self,
        name: &str,
        _type_hint: wasmtime_wizer::ValType,
    ) -> impl Future<Output = SnapshotVal> + Send {
        let global = self
            .instance
            .get_global(&mut *self.store, name)
            .expect("wizer asked for a global it exported");
        let value = match global.get(&mut *self.store) {
            Val::I32(x) => SnapshotVal::I32(x),
            Val::I64(x) => SnapshotVal::I64(x),
            Val::F32(x) => SnapshotVal::F32(x),
            Val::F64(x) => SnapshotVal::F64(x),
            Val::V128(x) => SnapshotVal::V128(x.as_u128()),
            other => panic!("unsupported global type in the guest: {other:?}"),
        };
        async move { value }
    }

    fn memory_contents(
        &mut self,
        name: &str,
        contents: impl FnOnce(&[u8]) + Send,
    ) -> impl Future<Output = ()> + Send {
        let memory = self
            .instance
            .get_memory(&mut *self.store, name)
            .expect("wizer asked for a memory it exported");
        contents(memory.data(&*self.store));
        async {}
    }
}

/// Drives a future that never waits (everything above is synchronous) to completion.
fn block_on<F: Future>(fut: F) -> F::Output {
    let mut fut = pin!(fut);
    let mut cx = TaskContext::from_waker(Waker::noop());
    loop {
        if let Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
            return v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::host::tests::module;
    use wasm_encoder::Instruction;

    fn init_module(init: Vec<Instruction<'static>>, msg_len: i32) -> Vec<u8> {
        module(&[
            ("void:stpr_init", init),
            ("stpr_msg_len", vec![Instruction::I32Const(msg_len)]),
        ])
    }

    #[test]
    fn a_failed_lock_down_is_never_snapshotted() {
        // The real guest aborts (a trap) or leaves a message when its lock-down fails.
        let trapping = init_module(vec![Instruction::Unreachable], 0);
        let err = preinitialize(&trapping).unwrap_err();
        assert!(format!("{err:#}").contains("stpr_init"), "{err:#}");
        let messaged = init_module(vec![], 12);
        let err = preinitialize(&messaged).unwrap_err();
        assert!(format!("{err:#}").contains("failed lock-down"), "{err:#}");
        let fine = init_module(vec![], 0);
        assert!(preinitialize(&fine).is_ok());
    }
}
