//! Box queries: a compiled predicate evaluated over whole boxes in interval arithmetic,
//! inside wasmtime.
//!
//! The evaluator is stpr-ir's ([`stpr_ir::interval`]), built alone into a small wasm
//! module (guest-sdk/interval) and run under the predicate's limits: fuel per box and
//! per batch, the memory cap, the call deadline cut to the predicate's time budget, and
//! the wasm stack limit. The host only copies IR bytes and boxes in and verdict bytes
//! out; it never evaluates predicate logic.
//!
//! One instance serves all of a predicate's box queries. Unlike a Python instance it
//! holds no state a predicate can shape: the IR is data, decoded once and never
//! changed, and the evaluator is a pure function of it and the box. After a trap the
//! instance is dropped and the next call makes a new one.
//!
//! Every limit, trap or protocol slip answers [`BoxVerdict::Unknown`] for the boxes it
//! touches: Unknown proves nothing either way, so no limit ever becomes "allowed" (or
//! "forbidden").

use std::sync::Arc;
use std::time::Instant;

use wasmtime::{InstancePre, Linker, Memory, Module, Store, TypedFunc};

use crate::audit::Outcome;
use crate::cache::{cache_key, ArtifactCache, Lookup};
use crate::host::HostState;
use crate::predicate::{classify_trap, on_guest_stack, outcome_of, CallDeadline, Predicate};
use crate::sandbox::{ticks_until, Inner};
use crate::verdict::abi;
use crate::PointError;

pub use stpr_ir::interval::BoxVerdict;

/// The interval guest, built by build.rs from ../guest-sdk/interval.
pub static INTERVAL_WASM: &[u8] = include_bytes!(env!("STPR_INTERVAL_WASM_PATH"));
/// sha256 of [`INTERVAL_WASM`] (hex), taken by build.rs.
pub(crate) const INTERVAL_WASM_SHA256: &str = env!("STPR_INTERVAL_WASM_SHA256");

/// Boxes per call into the guest (its buffers hold this many).
pub const MAX_BOXES: usize = 4096;

/// The result of one [`Predicate::classify_boxes`] call.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxEvaluation {
    /// One verdict per box, in order.
    pub verdicts: Vec<BoxVerdict>,
    /// The first limit hit, or `Ok`.
    pub outcome: Outcome,
    /// Why the boxes are unanswered when a limit was hit, or why the predicate answers
    /// no box queries at all (the interpreted tier).
    pub message: Option<String>,
}

/// The interval guest compiled for a sandbox's engine, shared by its predicates (the
/// loads' lowering makes instances of it too: `predicate::lower_in_guest`).
pub(crate) struct IntervalModule {
    pub(crate) pre: InstancePre<HostState>,
}

impl IntervalModule {
    /// Compiles the interval guest (or loads it from the artifact cache) and links it.
    pub(crate) fn new(
        engine: &wasmtime::Engine,
        cache: Option<&ArtifactCache>,
    ) -> Result<IntervalModule, String> {
        let key = cache_key(engine, INTERVAL_WASM_SHA256, "interval-v1");
        let cached = match cache.map(|c| c.load(engine, &key)) {
            Some(Lookup::Hit(m)) => Some(m),
            _ => None,
        };
        let module = match cached {
            Some(m) => m,
            None => {
                let m = Module::new(engine, INTERVAL_WASM)
                    .map_err(|e| format!("compiling the interval guest: {e:#}"))?;
                if let (Some(c), Ok(bytes)) = (cache, m.serialize()) {
                    // A cache that cannot be written only costs the next run time.
                    let _ = c.store(&key, &bytes);
                }
                m
            }
        };
        crate::sandbox::build_memory_image(&module)
            .map_err(|e| format!("building the interval guest's memory image: {e:#}"))?;
        // The lowering's parser seeds hash maps (WASI random_get): the Python guest's
        // deterministic, no-access WASI stubs serve it too; any other import traps.
        let mut linker = Linker::new(engine);
        crate::host::define_imports(&mut linker, &module)
            .and_then(|()| linker.define_unknown_imports_as_traps(&module))
            .map_err(|e| format!("linking the interval guest: {e:#}"))?;
        let pre = linker
            .instantiate_pre(&module)
            .map_err(|e| format!("linking the interval guest: {e:#}"))?;
        Ok(IntervalModule { pre })
    }
}

/// A predicate's interval instance with its IR loaded.
pub(crate) struct IntervalLive {
    store: Store<HostState>,
    memory: Memory,
    boxes: TypedFunc<(u32, u32, u32), u32>,
    boxes_buf: u32,
    out_buf: u32,
}

impl IntervalLive {
    /// A new instance with `ir` decoded and validated inside it. Loading is charged
    /// to `fuel` (the load's budget) and bounded by `deadline`.
    fn start(
        inner: &Inner,
        module: &IntervalModule,
        ir: &[u8],
        fuel: u64,
        deadline: Instant,
    ) -> Result<(IntervalLive, u64), (Outcome, String)> {
        let fail = |store: &Store<HostState>, e: wasmtime::Error| {
            let (kind, msg) = classify_trap(&e, store.data());
            (
                outcome_of(kind),
                format!("loading the interval evaluator: {msg}"),
            )
        };
        let mut store = inner
            .fresh_store()
            .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
        store
            .set_fuel(fuel)
            .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
        store.set_epoch_deadline(ticks_until(deadline));
        let instance = match module.pre.instantiate(&mut store) {
            Ok(i) => i,
            Err(e) => return Err(fail(&store, e)),
        };
        let proto = |what: &str| (Outcome::Trap, format!("the interval guest has no {what}"));
        let memory = instance
            .get_memory(&mut store, "memory")
            .ok_or_else(|| proto("memory"))?;
        let alloc = instance
            .get_typed_func::<u32, u32>(&mut store, "stpr_alloc")
            .map_err(|_| proto("stpr_alloc"))?;
        let load = instance
            .get_typed_func::<(u32, u32), i32>(&mut store, "stpr_interval_load")
            .map_err(|_| proto("stpr_interval_load"))?;
        let boxes = instance
            .get_typed_func::<(u32, u32, u32), u32>(&mut store, "stpr_interval_boxes")
            .map_err(|_| proto("stpr_interval_boxes"))?;
        let mut call = || -> wasmtime::Result<(i32, u32, u32)> {
            let at = alloc.call(&mut store, ir.len() as u32)?;
            memory.write(&mut store, at as usize, ir)?;
            let status = load.call(&mut store, (at, ir.len() as u32))?;
            let boxes_buf = alloc.call(&mut store, (MAX_BOXES * abi::BOX_F64S * 8) as u32)?;
            let out_buf = alloc.call(&mut store, MAX_BOXES as u32)?;
            Ok((status, boxes_buf, out_buf))
        };
        let (status, boxes_buf, out_buf) = match call() {
            Ok(v) => v,
            Err(e) => return Err(fail(&store, e)),
        };
        if status != 0 {
            return Err((
                Outcome::Trap,
                format!("the interval guest refused the IR (status {status})"),
            ));
        }
        let used = fuel.saturating_sub(store.get_fuel().unwrap_or(0));
        Ok((
            IntervalLive {
                store,
                memory,
                boxes,
                boxes_buf,
                out_buf,
            },
            used,
        ))
    }

    /// Verdicts for up to [`MAX_BOXES`] boxes, written into `out` (which the caller
    /// filled with Unknown); a trap leaves the boxes from the trap on Unknown.
    fn run(&mut self, boxes: &[[f64; 6]], out: &mut [BoxVerdict]) -> wasmtime::Result<()> {
        let n = boxes.len();
        let mem = self.memory.data_mut(&mut self.store);
        let (bb, ob) = (self.boxes_buf as usize, self.out_buf as usize);
        let len = n * abi::BOX_F64S * 8;
        if bb + len > mem.len() || ob + n > mem.len() {
            return Err(wasmtime::Error::msg("the interval guest's buffers moved"));
        }
        for (d, v) in mem[bb..bb + len]
            .chunks_exact_mut(8)
            .zip(boxes.iter().flatten())
        {
            d.copy_from_slice(&v.to_le_bytes());
        }
        // 0xFF is no verdict: a box the guest never reached stays Unknown.
        mem[ob..ob + n].fill(0xFF);
        let r = self
            .boxes
            .call(&mut self.store, (self.boxes_buf, n as u32, self.out_buf));
        let mem = self.memory.data(&self.store);
        for (o, &code) in out.iter_mut().zip(&mem[ob..ob + n]) {
            *o = match code {
                abi::BOX_ALLOWED => BoxVerdict::Allowed,
                abi::BOX_FORBIDDEN => BoxVerdict::Forbidden,
                _ => BoxVerdict::Unknown,
            };
        }
        match r? {
            answered if answered as usize == n => Ok(()),
            answered => Err(wasmtime::Error::msg(format!(
                "the interval guest answered {answered} of {n} boxes"
            ))),
        }
    }
}

impl Predicate {
    /// What the predicate does on every point of each box
    /// (`[xmin, xmax, ymin, ymax, zmin, zmax]`), by interval evaluation of its
    /// compiled IR inside the sandbox: [`BoxVerdict::Forbidden`] (no point returns
    /// False: each returns True or raises, and an error counts as forbidden) and
    /// [`BoxVerdict::Allowed`] (every point returns False) are proofs about every point
    /// of the closed box, [`BoxVerdict::Unknown`] proves nothing. Interpreted predicates answer Unknown
    /// for every box (the message says why), as does any box a limit stopped.
    ///
    /// Each box may use `Limits::fuel_per_point` fuel, a call at most
    /// `Limits::fuel_per_batch`; the call deadline and the predicate's time budget
    /// apply as for points.
    pub fn classify_boxes(&mut self, boxes: &[[f64; 6]]) -> BoxEvaluation {
        let mut verdicts = vec![BoxVerdict::Unknown; boxes.len()];
        let Some(compiled) = self.compiled.clone() else {
            return BoxEvaluation {
                verdicts,
                outcome: Outcome::Ok,
                message: Some(
                    "interpreted predicates answer no box queries (only compiled ones do)".into(),
                ),
            };
        };
        let started = Instant::now();
        let limits = self.sandbox.limits().clone();
        let call = CallDeadline::new(&limits, self.spent, started);
        let inner = self.sandbox.inner.clone();
        let result = on_guest_stack(&limits, || {
            self.boxes_on_stack(&inner, &compiled.ir, boxes, &mut verdicts, &call)
        });
        let (outcome, message) = match result {
            Ok(r) => r,
            Err(msg) => (Outcome::Trap, Some(msg)),
        };
        let spent = started.elapsed();
        self.spent += spent;
        self.audit.wall_seconds += spent.as_secs_f64();
        self.audit.box_queries += boxes.len() as u64;
        if self.audit.outcome == Outcome::Ok && outcome != Outcome::Ok {
            self.audit.outcome = outcome;
            self.audit.message = message.clone();
        }
        BoxEvaluation {
            verdicts,
            outcome,
            message,
        }
    }

    fn boxes_on_stack(
        &mut self,
        inner: &Arc<Inner>,
        ir: &[u8],
        boxes: &[[f64; 6]],
        verdicts: &mut [BoxVerdict],
        call: &CallDeadline,
    ) -> (Outcome, Option<String>) {
        let limits = &inner.limits;
        let module = match inner.interval_module() {
            Ok(m) => m,
            Err(e) => return (Outcome::Trap, Some(e)),
        };
        let mut done = 0;
        while done < boxes.len() {
            if Instant::now() >= call.at {
                return (
                    Outcome::Deadline,
                    Some(call.text_for(done, boxes.len(), "boxes")),
                );
            }
            if self.interval.is_none() {
                match IntervalLive::start(inner, module, ir, limits.fuel_load, call.at) {
                    Ok((live, fuel)) => {
                        self.audit.box_fuel += fuel;
                        self.audit.instances += 1;
                        self.interval = Some(live);
                    }
                    Err((outcome, msg)) => return (outcome, Some(msg)),
                }
            }
            let Some(live) = self.interval.as_mut() else {
                break;
            };
            let end = (done + MAX_BOXES).min(boxes.len());
            let chunk = &boxes[done..end];
            let fuel = limits
                .fuel_per_point
                .saturating_mul(chunk.len() as u64)
                .min(limits.fuel_per_batch);
            if live.store.set_fuel(fuel).is_err() {
                return (Outcome::Trap, Some("could not set the fuel".into()));
            }
            live.store.set_epoch_deadline(ticks_until(call.at));
            let r = live.run(chunk, &mut verdicts[done..end]);
            self.audit.box_fuel += fuel.saturating_sub(live.store.get_fuel().unwrap_or(0));
            if let Err(e) = r {
                let (kind, msg) = classify_trap(&e, live.store.data());
                // The instance may be mid-way through anything: start afresh next time.
                self.interval = None;
                let msg = match kind {
                    PointError::Deadline => call.text_for(done, boxes.len(), "boxes"),
                    _ => format!("box queries {done}..{end}: {msg}"),
                };
                for v in &mut verdicts[done..] {
                    *v = BoxVerdict::Unknown;
                }
                return (outcome_of(kind), Some(msg));
            }
            done = end;
        }
        (Outcome::Ok, None)
    }
}
