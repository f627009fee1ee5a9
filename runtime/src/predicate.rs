//! A loaded predicate: its own instance, batch evaluation that survives traps, and the
//! running audit.
//!
//! # Isolation between calls
//! Every [`Predicate::evaluate`] call starts from a fresh instance (the load's own
//! instance for the first call; after that a new instance given the memory image
//! of the load's instance before any point ran on it, see `Pristine` and `Snapshot`,
//! or if there is none one that loads the source again), so nothing a predicate does
//! in one call, such as counting its calls, can change its answers in a later one.
//! Within one call the points share one instance (until a trap replaces it): a
//! predicate that keeps state can make a point's answer depend on the points before it
//! in the same call. The compiled tier is
//! different by construction: its code cannot keep state, so its one instance serves
//! every call (see `evaluate_compiled`).
//!
//! # Time
//! A call's deadline covers everything it does, reloads after traps included, and is
//! cut short by what is left of [`Limits::predicate_time`](crate::Limits), the
//! predicate's wall-clock budget over its whole life. Fuel for reloads is charged to
//! the batch. All guest code runs on a worker thread whose stack exceeds the wasm stack
//! limit (see [`on_guest_stack`]).

use std::time::{Duration, Instant};

use sha2::{Digest, Sha256};
use wasmtime::Result;
use wasmtime::{Memory, Store, Trap, TypedFunc};

use crate::audit::{Audit, FuelStats, Outcome};
use crate::compiled::{CompiledPredicate, Passes};
use crate::host::{guest_range, BatchFuelExhausted, GuestExit, GuestProtocol, HostState};
use crate::limits::Limits;
use crate::sandbox::{ticks_until, Sandbox};
use crate::tier::{Tier, TierUsed};
use crate::verdict::{abi, PointError, Verdict};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Points handed to the guest per call: bounds the guest-side buffers.
const CHUNK: usize = 4096;

/// Native stack for the host's own frames around and under the wasm (wasmtime's entry
/// and exit, libcalls, host stubs), on top of `Limits::max_wasm_stack`.
const HOST_STACK_HEADROOM: usize = 4 << 20;

/// Native stack a thread running guest code needs (see [`on_guest_stack`]).
fn guest_stack_size(limits: &Limits) -> usize {
    limits.max_wasm_stack.saturating_add(HOST_STACK_HEADROOM)
}

/// Runs `f` where at least `max_wasm_stack` plus headroom of native stack is free:
/// on the calling thread when it has that much left, else on a fresh thread with a
/// stack that large. wasmtime stops wasm at `max_wasm_stack` but does not check that
/// the calling thread has that much stack: on a small thread (2 MiB is Rust's default)
/// deep wasm recursion would overflow the host's stack and abort the process. A scoped
/// thread costs tens of microseconds: small next to a load or a batch, large next to
/// a box query, which is why a thread with room (the main one) runs `f` itself.
pub(crate) fn on_guest_stack<R: Send>(
    limits: &Limits,
    f: impl FnOnce() -> R + Send,
) -> std::result::Result<R, String> {
    let size = guest_stack_size(limits);
    if stacker::remaining_stack().is_some_and(|left| left >= size) {
        return Ok(f());
    }
    std::thread::scope(|scope| {
        let handle = std::thread::Builder::new()
            .name("stpr-guest".into())
            .stack_size(size)
            .spawn_scoped(scope, f)
            .map_err(|e| format!("could not start the sandbox's worker thread: {e}"))?;
        match handle.join() {
            Ok(r) => Ok(r),
            // A panic here is a bug in the host code: keep it a panic.
            Err(p) => std::panic::resume_unwind(p),
        }
    })
}

/// A predicate that did not load: why, and its audit (boxed: an `Err` stays small).
#[derive(Debug, Clone)]
pub struct Rejected {
    /// The audit of the failed load; `outcome` and `message` say why.
    pub audit: Box<Audit>,
}

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "predicate rejected ({}): {}",
            self.audit.outcome,
            self.audit.message.as_deref().unwrap_or("no message")
        )
    }
}

impl std::error::Error for Rejected {}

/// The result of one [`Predicate::evaluate`] call.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// One verdict per input point, in input order.
    pub verdicts: Vec<Verdict>,
    /// Fuel each point used (0 for points that never ran).
    pub fuel: Vec<u64>,
    /// `Ok` unless a limit or trap was hit during this call.
    pub outcome: Outcome,
    /// The limit's message, else the first per-point error's.
    pub message: Option<String>,
}

impl Evaluation {
    /// How many verdicts satisfy `pred`.
    pub fn count(&self, pred: impl Fn(&Verdict) -> bool) -> usize {
        self.verdicts.iter().filter(|v| pred(v)).count()
    }
}

/// One live guest instance with the predicate loaded in it.
struct Live {
    store: Store<HostState>,
    memory: Memory,
    eval: TypedFunc<(u32, u32, u32), u32>,
    msg_ptr: TypedFunc<(), u32>,
    msg_len: TypedFunc<(), u32>,
    points_buf: u32,
    out_buf: u32,
    /// Points have run on it: the next call needs a fresh instance.
    used: bool,
}

/// What the guest found when the source was loaded.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadInfo {
    /// `is_in_constraints_<obj>`.
    pub function: String,
    /// `get_bounding_box_<obj>` if defined.
    pub bbox_function: Option<String>,
    /// Its value, if defined and valid: finite, each min <= max, each span finite.
    pub bbox: Option<[f64; 6]>,
    /// Why the bounding-box function's value was refused, if it was.
    pub bbox_error: Option<String>,
}

/// An untrusted predicate in its own sandboxed instance.
pub struct Predicate {
    pub(crate) sandbox: Sandbox,
    source: String,
    object: Option<String>,
    info: LoadInfo,
    live: Option<Live>,
    pub(crate) audit: Audit,
    fuel_samples: crate::audit::FuelTally,
    /// Wall time used so far against `Limits::predicate_time`.
    pub(crate) spent: Duration,
    /// The state right after loading, to start later instances from.
    pristine: Snapshot,
    /// The compiled module when the points run on the compiled tier.
    pub(crate) compiled: Option<Arc<CompiledPredicate>>,
    /// Lowering (in the guest) plus compiling, when it was tried and succeeded.
    compile_time: Option<Duration>,
    /// The load's translation check (see `check_translation`), when it ran.
    translation_check_time: Option<Duration>,
    /// The interval evaluator's instance, made at the first box query.
    pub(crate) interval: Option<crate::interval::IntervalLive>,
    /// The compiled module's instance, made at the first call and kept (see
    /// `evaluate_compiled`); dropped after a trap.
    compiled_live: Option<CompiledLive>,
    /// The two-lane module was asked for (see `pair_when_worth_it`).
    pairing_tried: bool,
    /// What the guest printed during a kept load (there is no instance to ask).
    kept_output: String,
}

/// A compiled predicate's store and instance between calls.
struct CompiledLive {
    store: wasmtime::Store<HostState>,
    instance: crate::compiled::CompiledInstance,
}

/// Bytes per wasm page.
const WASM_PAGE: usize = 64 << 10;

/// A compiled predicate's load, kept by its sandbox (see `Inner::loads`): loading the
/// same source again (validation and then planning, a plan repeated in one process)
/// runs no guest code. Only successful compiled loads are kept, and a sandbox's limits
/// never change, so a kept load is what loading again would give (fuel and memory are
/// deterministic; a load that ran out of time is not kept). Its interpreted instance
/// is made at the first interpreted call, if one comes.
pub(crate) struct KeptLoad {
    info: LoadInfo,
    compiled: Arc<CompiledPredicate>,
    compile_time: Option<Duration>,
    audit: Audit,
    spent: Duration,
    output: String,
}

/// Loads kept per sandbox at most (then all are dropped rather than grow).
const KEPT_LOADS: usize = 256;

fn load_key(source: &str, object: Option<&str>, tier: Tier) -> [u8; 32] {
    let mut h = Sha256::new();
    for part in [
        format!("{tier:?}").as_bytes(),
        object.unwrap_or("").as_bytes(),
        source.as_bytes(),
    ] {
        h.update((part.len() as u64).to_le_bytes());
        h.update(part);
    }
    h.finalize().into()
}

/// When a predicate's [`Pristine`] state is taken: at the load for an interpreted
/// predicate, at the first interpreted call for a compiled one, which most never make
/// (comparing the guest's memory with a fresh instance's is most of a load's time).
/// Either way it is taken from the load's own instance before any point ran on it.
enum Snapshot {
    /// Not taken yet; the load's instance is untouched, or there is none yet (a kept
    /// load: the first interpreted call loads one, and it is taken from that).
    Pending,
    Taken(Pristine),
    /// None: later instances load the source again (slower, the same answers).
    Off,
}

impl Snapshot {
    /// The snapshot of `live`, an instance no point has run on.
    fn of(sandbox: &Sandbox, live: &Live) -> Snapshot {
        Pristine::capture(sandbox, live).map_or(Snapshot::Off, Snapshot::Taken)
    }
}

/// A predicate's state right after its load, as the linear-memory pages that differ
/// from a fresh instance's. Writing them into a new (copy-on-write) instance gives the
/// state a fresh load would, in a fraction of its time and with no guest code run.
/// That is all the state there is: the guest's only global, its stack pointer, is
/// back at its initial value between calls, and its table never changes.
struct Pristine {
    size: usize,
    pages: Vec<(usize, Vec<u8>)>,
    points_buf: u32,
    out_buf: u32,
}

impl Pristine {
    fn capture(sandbox: &Sandbox, live: &Live) -> Result<Pristine> {
        let inner = &sandbox.inner;
        let mut store = inner.fresh_store()?;
        let instance = inner.pre.instantiate(&mut store)?;
        let fresh = instance
            .get_memory(&mut store, "memory")
            .ok_or_else(|| wasmtime::Error::msg("the guest exports no memory"))?;
        let fresh = fresh.data(&store);
        let loaded = live.memory.data(&live.store);
        let mut pages = Vec::new();
        for off in (0..loaded.len()).step_by(WASM_PAGE) {
            let page = &loaded[off..(off + WASM_PAGE).min(loaded.len())];
            let same = match fresh.get(off..off + page.len()) {
                Some(f) => f == page,
                None => page.iter().all(|&b| b == 0),
            };
            if !same {
                pages.push((off, page.to_vec()));
            }
        }
        Ok(Pristine {
            size: loaded.len(),
            pages,
            points_buf: live.points_buf,
            out_buf: live.out_buf,
        })
    }

    /// A new instance in this state, ready for points.
    fn restore(
        &self,
        sandbox: &Sandbox,
        audit: &mut Audit,
        deadline: Instant,
    ) -> Result<Live, (Outcome, String)> {
        let inner = &sandbox.inner;
        let err =
            |e: wasmtime::Error| (Outcome::Trap, format!("restoring a fresh instance: {e:#}"));
        let mut store = inner.fresh_store().map_err(err)?;
        store.set_epoch_deadline(ticks_until(deadline));
        audit.instances += 1;
        let instance = inner.pre.instantiate(&mut store).map_err(err)?;
        let memory = instance
            .get_memory(&mut store, "memory")
            .ok_or_else(|| (Outcome::Trap, "the guest exports no memory".to_owned()))?;
        let have = memory.data_size(&store);
        if self.size > have {
            // Through the limiter like any growth: the cap still holds.
            memory
                .grow(&mut store, ((self.size - have) / WASM_PAGE) as u64)
                .map_err(|e| {
                    (
                        Outcome::MemoryLimit,
                        format!("restoring a fresh instance: {e:#}"),
                    )
                })?;
        }
        for (off, bytes) in &self.pages {
            memory
                .write(&mut store, *off, bytes)
                .map_err(|e| err(e.into()))?;
        }
        let eval = instance
            .get_typed_func::<(u32, u32, u32), u32>(&mut store, "stpr_eval")
            .map_err(err)?;
        let msg_ptr = instance
            .get_typed_func::<(), u32>(&mut store, "stpr_msg_ptr")
            .map_err(err)?;
        let msg_len = instance
            .get_typed_func::<(), u32>(&mut store, "stpr_msg_len")
            .map_err(err)?;
        Ok(Live {
            store,
            memory,
            eval,
            msg_ptr,
            msg_len,
            points_buf: self.points_buf,
            out_buf: self.out_buf,
            used: false,
        })
    }
}

/// What one load may use: fuel (capped by the batch's when reloading) and a deadline.
struct LoadBudget {
    fuel: u64,
    deadline: Instant,
}

/// Checks a bounding box the guest reported (the guest checks too; the host does not
/// take its word): every value finite, min <= max, and every span finite.
pub(crate) fn check_bbox(b: &[f64; 6]) -> std::result::Result<(), String> {
    const NAMES: [&str; 6] = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"];
    for (k, v) in b.iter().enumerate() {
        if !v.is_finite() {
            return Err(format!("bounding box {} = {v} is not finite", NAMES[k]));
        }
    }
    for axis in 0..3 {
        let (lo, hi) = (b[2 * axis], b[2 * axis + 1]);
        if lo > hi {
            return Err(format!(
                "bounding box {} = {lo} is above {} = {hi}",
                NAMES[2 * axis],
                NAMES[2 * axis + 1]
            ));
        }
        if !(hi - lo).is_finite() {
            return Err(format!(
                "bounding box {} - {} = {hi} - {lo} overflows: the span must be finite",
                NAMES[2 * axis + 1],
                NAMES[2 * axis]
            ));
        }
    }
    Ok(())
}

fn has_unsafe_char(s: &str) -> bool {
    s.chars().any(abi::is_unsafe_char)
}

impl Predicate {
    pub(crate) fn load(
        sandbox: Sandbox,
        source: &str,
        object: Option<&str>,
        tier: Tier,
    ) -> Result<Predicate, Rejected> {
        Predicate::load_translated(sandbox, source, object, tier, None)
    }

    /// [`Predicate::load`], with `translation` in place of the lowering's IR when given
    /// (such a load is never kept).
    pub(crate) fn load_translated(
        sandbox: Sandbox,
        source: &str,
        object: Option<&str>,
        tier: Tier,
        translation: Option<&[u8]>,
    ) -> Result<Predicate, Rejected> {
        let started = Instant::now();
        let limits = sandbox.limits().clone();
        let mut audit = Audit {
            function: String::new(),
            source_sha256: hex::encode(Sha256::digest(source.as_bytes())),
            points: 0,
            forbidden: 0,
            allowed: 0,
            errors: 0,
            fuel: FuelStats::default(),
            load_fuel: 0,
            peak_memory_bytes: 0,
            wall_seconds: 0.0,
            time_budget_seconds: limits.predicate_time.as_secs_f64(),
            instances: 0,
            outcome: Outcome::Ok,
            message: None,
            output_dropped_bytes: 0,
            tier: TierUsed::Interpreted,
            tier_reason: None,
            box_queries: 0,
            box_fuel: 0,
        };
        let key = load_key(source, object, tier);
        if tier != Tier::Interpreted && translation.is_none() {
            let kept = sandbox
                .inner
                .loads
                .lock()
                .ok()
                .and_then(|k| k.get(&key).cloned());
            if let Some(k) = kept {
                return Ok(Predicate {
                    sandbox,
                    source: source.to_owned(),
                    object: object.map(str::to_owned),
                    info: k.info.clone(),
                    live: None,
                    audit: k.audit.clone(),
                    fuel_samples: Default::default(),
                    spent: k.spent,
                    pristine: Snapshot::Pending,
                    compiled: Some(k.compiled.clone()),
                    compile_time: k.compile_time,
                    translation_check_time: None,
                    interval: None,
                    compiled_live: None,
                    pairing_tried: false,
                    kept_output: k.output.clone(),
                });
            }
        }
        let result = if object.is_some_and(has_unsafe_char) {
            Err((
                Outcome::LoadError,
                format!(
                    "the object name {:?} contains a control character",
                    object.unwrap_or_default()
                ),
            ))
        } else {
            let budget = LoadBudget {
                fuel: limits.fuel_load,
                deadline: started + limits.deadline.min(limits.predicate_time),
            };
            on_guest_stack(&limits, || {
                // The interpreted load is what says the source is a valid predicate, it
                // gives the bounding box the compiled one must equal, and it explains
                // compiled points' errors. Lowering and compiling need nothing from it:
                // they run beside it, on a thread of their own, and are checked against
                // it once both are done.
                // A source the interpreter refuses is not compiled (its lowering may
                // already be under way: it stops before the host compiles anything).
                let refused = AtomicBool::new(false);
                let (loaded, lowered) = std::thread::scope(|scope| {
                    let lowering = (tier != Tier::Interpreted).then(|| {
                        std::thread::Builder::new()
                            .name("stpr-lower".into())
                            .stack_size(guest_stack_size(&limits))
                            .spawn_scoped(scope, || {
                                lower_and_compile(&sandbox, source, object, &budget, &refused, translation)
                            })
                    });
                    let loaded = instantiate_and_load(&sandbox, source, object, &mut audit, &budget);
                    refused.store(loaded.is_err(), Ordering::Relaxed);
                    let lowered = lowering.map(|spawned| match spawned {
                        Ok(h) => h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
                        // No thread: here, after the load, then.
                        Err(_) => lower_and_compile(
                            &sandbox,
                            source,
                            object,
                            &budget,
                            &refused,
                            translation,
                        ),
                    });
                    (loaded, lowered)
                });
                // The lowering's fuel was spent whether or not the load stands.
                audit.load_fuel += lowered.as_ref().map_or(0, |l| l.fuel);
                let (live, info) = loaded?;
                let compiled = match lowered {
                    None => Err("the interpreted tier was asked for".to_owned()),
                    Some(l) => {
                        let t0 = Instant::now();
                        l.compiled
                            .and_then(|c| check_compiled(&sandbox, c, &info))
                            .map(|c| (c, l.took + t0.elapsed()))
                    }
                };
                let compiled = match (compiled, tier) {
                    (Ok(c), _) => Some(c),
                    (Err(why), Tier::Compiled) => {
                        return Err((
                            Outcome::LoadError,
                            format!("the compiled tier was asked for, but the predicate is not compilable: {why}"),
                        ))
                    }
                    (Err(why), _) => {
                        audit.tier_reason = Some(why);
                        None
                    }
                };
                let pristine = match compiled {
                    Some(_) => Snapshot::Pending,
                    None => Snapshot::of(&sandbox, &live),
                };
                Ok((live, info, pristine, compiled))
            })
            .unwrap_or_else(|e| Err((Outcome::Trap, e)))
        };
        let spent = started.elapsed();
        audit.wall_seconds += spent.as_secs_f64();
        match result {
            Ok((live, info, pristine, compiled)) => {
                audit.function = info.function.clone();
                if compiled.is_some() {
                    audit.tier = TierUsed::Compiled;
                }
                let (compiled, compile_time) = match compiled {
                    Some((c, t)) => (Some(c), Some(t)),
                    None => (None, None),
                };
                let output = String::from_utf8_lossy(&live.store.data().output).into_owned();
                let mut p = Predicate {
                    sandbox,
                    source: source.to_owned(),
                    object: object.map(str::to_owned),
                    info,
                    live: Some(live),
                    audit,
                    fuel_samples: Default::default(),
                    spent,
                    pristine,
                    compiled,
                    compile_time,
                    translation_check_time: None,
                    interval: None,
                    compiled_live: None,
                    pairing_tried: false,
                    kept_output: String::new(),
                };
                if p.compiled.is_some() {
                    p.check_translation();
                }
                let keep = translation.is_none();
                if let (Some(c), true, Ok(mut kept)) =
                    (&p.compiled, keep, p.sandbox.inner.loads.lock())
                {
                    if kept.len() >= KEPT_LOADS {
                        kept.clear();
                    }
                    kept.insert(
                        key,
                        Arc::new(KeptLoad {
                            info: p.info.clone(),
                            compiled: c.clone(),
                            compile_time,
                            audit: p.audit.clone(),
                            spent: p.spent,
                            output,
                        }),
                    );
                }
                Ok(p)
            }
            Err((outcome, message)) => {
                audit.outcome = outcome;
                audit.message = Some(message);
                Err(Rejected {
                    audit: Box::new(audit),
                })
            }
        }
    }

    /// The compiled tier's generated Wasm module, when the predicate compiled (for
    /// inspecting the code generator's output).
    pub fn compiled_wasm(&self) -> Option<&[u8]> {
        self.compiled.as_ref().map(|c| c.wasm.as_slice())
    }

    /// The compiled tier's IR bytes (as lowered by the guest, decoded and validated).
    pub fn compiled_ir(&self) -> Option<&[u8]> {
        self.compiled.as_ref().map(|c| c.ir.as_slice())
    }

    /// The tier the points run on.
    pub fn tier(&self) -> TierUsed {
        self.audit.tier
    }

    /// Why the predicate is not compiled (`None` when it is).
    pub fn tier_reason(&self) -> Option<&str> {
        self.audit.tier_reason.as_deref()
    }

    /// The passes of the compiled module the points run on now, if compiled (see
    /// [`PAIRING_POINTS`]).
    pub fn compiled_passes(&self) -> Option<Passes> {
        self.compiled.as_ref().map(|c| {
            if c.paired {
                Passes::Paired
            } else {
                Passes::Scalar
            }
        })
    }

    /// Lowering in the guest plus compiling the module at the load (`None` unless
    /// compiled; a module found in the sandbox's in-memory cache is not compiled
    /// again). The two-lane module's later compile is in the audit's wall time.
    pub fn compile_time(&self) -> Option<Duration> {
        self.compile_time
    }

    /// How long the load's translation check took (both tiers on the probe set), when
    /// the load compiled the predicate.
    pub fn translation_check_time(&self) -> Option<Duration> {
        self.translation_check_time
    }

    /// What the guest found at load: the function names and the bounding box.
    pub fn info(&self) -> &LoadInfo {
        &self.info
    }

    /// The predicate's Python source.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The audit so far: loading plus every `evaluate` call.
    pub fn audit(&self) -> Audit {
        let mut a = self.audit.clone();
        a.fuel = self.fuel_samples.stats();
        a
    }

    /// What the guest printed (capped by `Limits::output_bytes`) on its current
    /// instance. Guest text: escape it ([`crate::escape_for_terminal`]) before printing.
    pub fn output(&self) -> String {
        match &self.live {
            Some(l) => String::from_utf8_lossy(&l.store.data().output).into_owned(),
            None => self.kept_output.clone(),
        }
    }

    /// Evaluates every point, on a fresh instance (see the module docs: no state
    /// survives from an earlier call). Never fails as a whole: a point the predicate
    /// cannot answer is a [`Verdict::Error`], and a trap on one point costs only that
    /// point (evaluation resumes on a fresh instance). Only a batch-wide limit (the
    /// batch's fuel, the deadline, the predicate's time budget) leaves later points
    /// unanswered ([`PointError::NotRun`] or [`PointError::Deadline`]).
    pub fn evaluate(&mut self, points: &[[f64; 3]]) -> Evaluation {
        let limits = self.sandbox.limits().clone();
        match on_guest_stack(&limits, || {
            if self.compiled.is_some() {
                self.evaluate_compiled(points)
            } else {
                self.evaluate_interpreted(points)
            }
        }) {
            Ok(e) => e,
            Err(msg) => Evaluation {
                verdicts: vec![Verdict::Error(PointError::NotRun); points.len()],
                fuel: vec![0; points.len()],
                outcome: Outcome::Trap,
                message: Some(msg),
            },
        }
    }

    fn evaluate_interpreted(&mut self, points: &[[f64; 3]]) -> Evaluation {
        self.evaluate_interpreted_by(points, None)
    }

    /// The interpreted tier's `evaluate`, by the deadline of the call it serves
    /// (`within`: a compiled call asking about some of its points) or its own.
    fn evaluate_interpreted_by(
        &mut self,
        points: &[[f64; 3]],
        within: Option<&CallDeadline>,
    ) -> Evaluation {
        let started = Instant::now();
        let limits = self.sandbox.limits().clone();
        let n = points.len();
        let mut verdicts = vec![Verdict::Error(PointError::NotRun); n];
        let mut fuel = vec![0u64; n];
        let mut outcome = Outcome::Ok;
        let mut limit_message: Option<String> = None;
        let mut first_error: Option<String> = None;
        let stop =
            |kind: PointError, msg: String, outcome: &mut Outcome, lm: &mut Option<String>| {
                if *outcome == Outcome::Ok {
                    *outcome = outcome_of(kind);
                    *lm = Some(msg);
                }
            };

        let call = within
            .cloned()
            .unwrap_or_else(|| CallDeadline::new(&limits, self.spent, started));
        let deadline = call.at;
        let deadline_text = |i: usize| call.text(i, n);
        if matches!(self.pristine, Snapshot::Pending) {
            self.pristine = match &self.live {
                Some(live) if !live.used => Snapshot::of(&self.sandbox, live),
                // A kept load: taken from the instance the loop below loads.
                None => Snapshot::Pending,
                Some(_) => Snapshot::Off,
            };
        }
        // A fresh instance for every call: the load's own is fresh until points ran.
        if self.live.as_ref().is_some_and(|l| l.used) {
            self.retire_live();
        }
        let mut batch_left = limits.fuel_per_batch;
        let mut i = 0;
        let mut traps = 0u32;
        while i < n {
            if Instant::now() >= deadline {
                stop(
                    PointError::Deadline,
                    deadline_text(i),
                    &mut outcome,
                    &mut limit_message,
                );
                for v in &mut verdicts[i..] {
                    *v = Verdict::Error(PointError::Deadline);
                }
                break;
            }
            if self.live.is_none() {
                // Reloads come out of this call's fuel and deadline.
                let budget = LoadBudget {
                    fuel: limits.fuel_load.min(batch_left),
                    deadline,
                };
                let before = self.audit.load_fuel;
                let reload = match &self.pristine {
                    Snapshot::Taken(p) => p.restore(&self.sandbox, &mut self.audit, deadline),
                    _ => instantiate_and_load(
                        &self.sandbox,
                        &self.source,
                        self.object.as_deref(),
                        &mut self.audit,
                        &budget,
                    )
                    .map(|(live, _)| live),
                };
                batch_left = batch_left.saturating_sub(self.audit.load_fuel - before);
                match reload {
                    Ok(live) => {
                        if matches!(self.pristine, Snapshot::Pending) {
                            self.pristine = Snapshot::of(&self.sandbox, &live);
                        }
                        self.live = Some(live)
                    }
                    Err((o, m)) => {
                        // The same source loaded before; failing now means a limit.
                        let kind = match o {
                            Outcome::OutOfFuel => PointError::OutOfFuel,
                            Outcome::MemoryLimit => PointError::MemoryLimit,
                            Outcome::Deadline => PointError::Deadline,
                            Outcome::StackOverflow => PointError::StackOverflow,
                            _ => PointError::Trap,
                        };
                        let m = if kind == PointError::Deadline {
                            deadline_text(i)
                        } else if kind == PointError::OutOfFuel && budget.fuel < limits.fuel_load {
                            "the batch's fuel budget is used up".to_owned()
                        } else {
                            m
                        };
                        stop(
                            kind,
                            format!("reloading the predicate failed: {m}"),
                            &mut outcome,
                            &mut limit_message,
                        );
                        if kind == PointError::Deadline {
                            for v in &mut verdicts[i..] {
                                *v = Verdict::Error(PointError::Deadline);
                            }
                        }
                        break;
                    }
                }
                // The reload took time: check the deadline again before running points.
                continue;
            }
            let Some(live) = self.live.as_mut() else {
                break;
            };
            live.used = true;
            let end = (i + CHUNK).min(n);
            let chunk = &points[i..end];
            let ticks = ticks_until(deadline);
            match run_chunk(live, chunk, limits.fuel_per_point, batch_left, ticks) {
                Ok(res) => {
                    let mut guest_limit = None;
                    for (k, code) in res.codes.iter().enumerate() {
                        verdicts[i + k] = Verdict::from_guest(*code);
                        fuel[i + k] = res.used.get(k).copied().unwrap_or(0);
                        if guest_limit.is_none() && Verdict::guest_limit(*code) {
                            guest_limit = Some((i + k, *code));
                        }
                    }
                    // The host's own record of a refused growth says more: it goes first.
                    mark_memory_denied(
                        &res.memory_denied,
                        i,
                        chunk.len(),
                        &mut verdicts,
                        points,
                        &limits,
                        &mut |m| stop(PointError::MemoryLimit, m, &mut outcome, &mut limit_message),
                    );
                    if let Some((at, code)) = guest_limit {
                        if let Verdict::Error(kind) = Verdict::from_guest(code) {
                            stop(
                                kind,
                                format!("point {at} {:?}: {}", points[at], guest_limit_text(code)),
                                &mut outcome,
                                &mut limit_message,
                            );
                        }
                    }
                    batch_left = res.batch_left;
                    if first_error.is_none() && !res.message.is_empty() {
                        first_error = Some(offset_message(&res.message, i));
                    }
                    i = end;
                }
                Err(t) => {
                    for k in 0..t.failed_at.min(t.codes.len()) {
                        verdicts[i + k] = Verdict::from_guest(t.codes[k]);
                        fuel[i + k] = t.used.get(k).copied().unwrap_or(0);
                    }
                    // Points before the trap whose growth was refused stay errors even
                    // though the predicate caught the MemoryError: fail-safe.
                    mark_memory_denied(
                        &t.memory_denied,
                        i,
                        t.failed_at,
                        &mut verdicts,
                        points,
                        &limits,
                        &mut |m| stop(PointError::MemoryLimit, m, &mut outcome, &mut limit_message),
                    );
                    batch_left = t.batch_left;
                    let (kind, msg) = (t.kind, t.message);
                    let at = i + t.failed_at;
                    self.retire_live(); // a trapped instance is dead: never reuse it
                    if at < n {
                        fuel[at] = t.failed_fuel;
                        stop(
                            kind,
                            format!("point {at} {:?}: {msg}", points[at]),
                            &mut outcome,
                            &mut limit_message,
                        );
                        if t.batch_wide {
                            for v in &mut verdicts[at..] {
                                *v = Verdict::Error(PointError::NotRun);
                            }
                            verdicts[at] = Verdict::Error(kind);
                            if kind == PointError::Deadline {
                                for v in &mut verdicts[at..] {
                                    *v = Verdict::Error(PointError::Deadline);
                                }
                            }
                            break;
                        }
                        verdicts[at] = Verdict::Error(kind);
                    }
                    i = at + 1;
                    traps += 1;
                    if traps >= limits.max_traps_per_batch && i < n {
                        let note = format!(
                            "; gave up after {traps} traps in one batch ({} points not run)",
                            n - i
                        );
                        if let Some(m) = &mut limit_message {
                            m.push_str(&note);
                        }
                        break;
                    }
                }
            }
        }

        if let Some(live) = &self.live {
            let s = live.store.data();
            self.audit.peak_memory_bytes = self.audit.peak_memory_bytes.max(s.memory.peak as u64);
        }
        self.finish(
            started,
            verdicts,
            fuel,
            false,
            outcome,
            limit_message,
            first_error,
        )
    }

    /// The audit's share of one call, and the call's result.
    /// Counts the call into the audit. `fuel_tallied`: the caller already added the
    /// points' fuel to the tally (the compiled tier does, a run per chunk).
    #[allow(clippy::too_many_arguments)]
    fn finish(
        &mut self,
        started: Instant,
        verdicts: Vec<Verdict>,
        fuel: Vec<u64>,
        fuel_tallied: bool,
        outcome: Outcome,
        limit_message: Option<String>,
        first_error: Option<String>,
    ) -> Evaluation {
        let n = verdicts.len();
        let forbidden = verdicts
            .iter()
            .filter(|v| **v == Verdict::Forbidden)
            .count();
        let allowed = verdicts.iter().filter(|v| **v == Verdict::Allowed).count();
        self.audit.forbidden += forbidden as u64;
        self.audit.allowed += allowed as u64;
        self.audit.errors += (n - forbidden - allowed) as u64;
        if !fuel_tallied {
            for (v, f) in verdicts.iter().zip(&fuel) {
                if !matches!(v, Verdict::Error(PointError::NotRun | PointError::Deadline)) || *f > 0
                {
                    self.fuel_samples.add(*f, 1);
                }
            }
        }
        self.audit.points += n as u64;
        let took = started.elapsed();
        self.spent += took;
        self.audit.wall_seconds += took.as_secs_f64();
        let message = limit_message.clone().or(first_error.clone());
        if self.audit.outcome == Outcome::Ok && outcome != Outcome::Ok {
            self.audit.outcome = outcome;
            self.audit.message = limit_message;
        } else if self.audit.message.is_none() {
            self.audit.message = first_error;
        }
        Evaluation {
            verdicts,
            fuel,
            outcome,
            message,
        }
    }

    /// The compiled tier's `evaluate`, under the same fuel, memory cap, deadline and
    /// time budget as the interpreted tier.
    ///
    /// One instance serves every call until a trap ends it. Unlike Python code, a
    /// compiled module cannot keep state: the IR has no memory operations, and the
    /// only memory the generated code reads is the points the host wrote for this
    /// call and the constant `exp` table, so no answer can depend on an earlier call.
    /// (A fresh instance per call cost ~10 ns a point in page faults.)
    ///
    /// Fuel: the store gets the batch's fuel. A point cannot use more than the
    /// module's [`CompiledPredicate::point_fuel_bound`] (straight-line code), which the
    /// load checked against `Limits::fuel_per_point`, so only the batch's fuel can run
    /// out; each point is charged the even share of its chunk's fuel.
    fn evaluate_compiled(&mut self, points: &[[f64; 3]]) -> Evaluation {
        // The switch's compile, if due, is part of this call's time.
        let started = Instant::now();
        self.pair_when_worth_it();
        let limits = self.sandbox.limits().clone();
        let n = points.len();
        let mut verdicts = vec![Verdict::Error(PointError::NotRun); n];
        let mut fuel = vec![0u64; n];
        let mut outcome = Outcome::Ok;
        let mut limit_message: Option<String> = None;
        let mut first_error: Option<(usize, u8)> = None;
        let call = CallDeadline::new(&limits, self.spent, started);
        let deadline = call.at;
        let deadline_text = |i: usize| call.text(i, n);
        let Some(compiled) = self.compiled.clone() else {
            return self.evaluate_interpreted(points);
        };
        let inner = self.sandbox.inner.clone();
        let setup = match self.compiled_live.take() {
            Some(live) => Ok(live),
            None => {
                self.audit.instances += 1;
                (|| -> Result<_> {
                    let (mut store, linker) = inner.compiled_store(&compiled)?;
                    let instance = compiled.instantiate(&mut store, linker)?;
                    Ok(CompiledLive { store, instance })
                })()
            }
        }
        .and_then(|mut live| {
            live.store.set_fuel(limits.fuel_per_batch)?;
            Ok(live)
        });
        let CompiledLive {
            mut store,
            instance,
        } = match setup {
            Ok(v) => v,
            Err(e) => {
                let msg = format!("instantiating the compiled predicate: {e:#}");
                return self.finish(
                    started,
                    verdicts,
                    fuel,
                    true,
                    Outcome::Trap,
                    Some(msg),
                    None,
                );
            }
        };
        let mut codes = vec![0xFFu8; crate::compiled::MAX_BATCH];
        // Points where an int left 64 bits: Python goes on with a big int, so the
        // interpreted tier answers them.
        let mut ask: Vec<usize> = Vec::new();
        let mut slow: Vec<std::ops::Range<usize>> = Vec::new();
        let mut i = 0;
        while i < n {
            let now = Instant::now();
            if now >= deadline {
                outcome = Outcome::Deadline;
                limit_message = Some(deadline_text(i));
                verdicts[i..].fill(Verdict::Error(PointError::Deadline));
                break;
            }
            store.set_epoch_deadline(ticks_until(deadline));
            let end = (i + crate::compiled::MAX_BATCH).min(n);
            let chunk = &points[i..end];
            let out = &mut codes[..chunk.len()];
            let before = store.get_fuel().unwrap_or(0);
            let result = instance.eval(&mut store, chunk, out);
            let used = before.saturating_sub(store.get_fuel().unwrap_or(0));
            let ran = match result {
                Ok(_) => chunk.len(),
                Err(_) => out.iter().take_while(|&&c| c != 0xFF).count(),
            };
            let share = used / (ran.max(1) as u64);
            fuel[i..i + ran].fill(share);
            let (dst, codes) = (&mut verdicts[i..i + ran], &out[..ran]);
            if matches!(result, Ok(0)) {
                self.fuel_samples.add(share, ran as u64);
                // No error and nothing for the interpreter: the common case, kept tight.
                for (d, &c) in dst.iter_mut().zip(codes) {
                    *d = Verdict::from_guest(c);
                }
            } else {
                // Tallied at the end: interpreted answers may add to these points' fuel.
                slow.push(i..i + ran);
                for (k, (d, &c)) in dst.iter_mut().zip(codes).enumerate() {
                    if c == crate::compiled::VERDICT_ASK_INTERPRETER {
                        ask.push(i + k);
                        continue;
                    }
                    *d = Verdict::from_guest(c);
                    if first_error.is_none() && c >= abi::CODE_RAISED {
                        first_error = Some((i + k, c));
                    }
                }
            }
            if let Err(e) = result {
                let at = i + ran;
                let (kind, msg) = classify_trap(&e, store.data());
                let msg = match kind {
                    PointError::OutOfFuel => "the batch's fuel budget is used up".to_owned(),
                    PointError::Deadline => deadline_text(at),
                    _ => format!(
                        "point {at} {:?}: {msg}",
                        points.get(at).copied().unwrap_or_default()
                    ),
                };
                outcome = outcome_of(kind);
                limit_message = Some(msg);
                let rest = if kind == PointError::Deadline {
                    PointError::Deadline
                } else {
                    PointError::NotRun
                };
                verdicts[at..].fill(Verdict::Error(rest));
                if at < n {
                    verdicts[at] = Verdict::Error(kind);
                }
                break;
            }
            i = end;
        }
        self.audit.peak_memory_bytes = self
            .audit
            .peak_memory_bytes
            .max(store.data().memory.peak as u64);
        if limit_message.is_none() {
            self.compiled_live = Some(CompiledLive { store, instance });
        }
        if !ask.is_empty() {
            let pts: Vec<[f64; 3]> = ask.iter().map(|&k| points[k]).collect();
            let e = self.uncounted_interpreted(&pts, &call);
            for (j, &k) in ask.iter().enumerate() {
                verdicts[k] = e.verdicts[j];
                fuel[k] = fuel[k].saturating_add(e.fuel[j]);
                if first_error.is_none()
                    && matches!(
                        e.verdicts[j],
                        Verdict::Error(PointError::Raised | PointError::NotBool)
                    )
                {
                    first_error = Some((k, abi::CODE_RAISED));
                }
            }
            if outcome == Outcome::Ok && e.outcome != Outcome::Ok {
                outcome = e.outcome;
                limit_message = e.message.map(|m| {
                    format!(
                        "asking the interpreted tier about points where an int left 64 bits: {m}"
                    )
                });
            }
        }
        for r in slow {
            for &f in &fuel[r] {
                self.fuel_samples.add(f, 1);
            }
        }
        // The compiled module only knows "raised" or "not a bool": Python's own text
        // comes from running that one point on the interpreted tier.
        let first_error = first_error.map(|(at, code)| {
            let (m, e) = self.interpreted_message(points[at], at, code, &call);
            // The interpreter hit a limit there (a memory bomb the compiled code never
            // builds): its more specific error and outcome stand.
            if let (Some(v @ Verdict::Error(k)), Outcome::Ok) = (e.verdicts.first(), outcome) {
                if e.outcome != Outcome::Ok
                    && !matches!(k, PointError::Raised | PointError::NotBool)
                {
                    verdicts[at] = *v;
                    outcome = e.outcome;
                    limit_message = Some(m.clone());
                }
            }
            m
        });
        self.finish(
            started,
            verdicts,
            fuel,
            true,
            outcome,
            limit_message,
            first_error,
        )
    }

    /// The interpreted tier's message for one point (the first compiled error of a
    /// call), without counting that point in the audit twice. Its time does count.
    fn interpreted_message(
        &mut self,
        p: [f64; 3],
        at: usize,
        code: u8,
        within: &CallDeadline,
    ) -> (String, Evaluation) {
        let e = self.uncounted_interpreted(&[p], within);
        let what = if code == abi::CODE_RAISED {
            "raised"
        } else {
            "returned something other than True or False"
        };
        let m = match (e.verdicts.first(), e.message.clone()) {
            (Some(Verdict::Error(_)), Some(m)) => offset_message(&m, at),
            (_, m) => format!(
                "point {at} ({}, {}, {}): {what} (compiled tier; the interpreted tier said {})",
                p[0],
                p[1],
                p[2],
                m.unwrap_or_else(|| "no error: a tier mismatch".into())
            ),
        };
        (m, e)
    }

    /// Translation validation, as defence in depth behind the lowering's tests: before
    /// its compiled module answers anything, the module and the interpreter answer
    /// [`translation_probes`]; on any difference the predicate runs interpreted and
    /// `tier_reason` names the point. Points where either tier hit a limit prove
    /// nothing and are skipped. The probes are part of the load: their time counts,
    /// their verdicts do not.
    fn check_translation(&mut self) {
        let started = Instant::now();
        let probes = translation_probes(self.info.bbox);
        let limits = self.sandbox.limits().clone();
        let saved = (self.audit.clone(), self.fuel_samples.mark(), self.spent);
        let answers = on_guest_stack(&limits, || {
            let compiled = self.evaluate_compiled(&probes);
            let call = CallDeadline::new(&limits, self.spent, Instant::now());
            let interpreted = self.uncounted_interpreted(&probes, &call);
            (compiled.verdicts, interpreted.verdicts)
        });
        let (instances, peak) = (self.audit.instances, self.audit.peak_memory_bytes);
        let took = started.elapsed();
        self.translation_check_time = Some(took);
        self.audit = saved.0;
        self.fuel_samples.rewind(saved.1);
        self.spent = saved.2 + took;
        self.audit.wall_seconds += took.as_secs_f64();
        self.audit.instances = instances;
        self.audit.peak_memory_bytes = peak;
        let answered = |v: &Verdict| {
            matches!(
                v,
                Verdict::Allowed
                    | Verdict::Forbidden
                    | Verdict::Error(PointError::Raised | PointError::NotBool)
            )
        };
        let differ = match &answers {
            Ok((c, i)) => c
                .iter()
                .zip(i)
                .zip(&probes)
                .find(|((a, b), _)| answered(a) && answered(b) && a != b)
                .map(|((a, b), p)| {
                    format!(
                        "the compiled and interpreted tiers differ at ({}, {}, {}): compiled {a:?}, interpreted {b:?}",
                        p[0], p[1], p[2]
                    )
                }),
            Err(e) => Some(format!("the translation check could not run: {e}")),
        };
        if let Some(why) = differ {
            self.compiled = None;
            self.compiled_live = None;
            self.audit.tier = TierUsed::Interpreted;
            self.audit.tier_reason = Some(why);
        }
    }

    /// The interpreted tier on points the compiled call already counted, by that call's
    /// deadline: the audit's counts are left alone, and so is its time, which the
    /// compiled call counts once (instances and fuel of loads do count).
    fn uncounted_interpreted(&mut self, pts: &[[f64; 3]], within: &CallDeadline) -> Evaluation {
        let time = (self.spent, self.audit.wall_seconds);
        let saved = (
            self.audit.points,
            self.audit.forbidden,
            self.audit.allowed,
            self.audit.errors,
            self.audit.outcome,
            self.audit.message.clone(),
            self.fuel_samples.mark(),
        );
        let e = self.evaluate_interpreted_by(pts, Some(within));
        (self.spent, self.audit.wall_seconds) = time;
        self.audit.points = saved.0;
        self.audit.forbidden = saved.1;
        self.audit.allowed = saved.2;
        self.audit.errors = saved.3;
        self.audit.outcome = saved.4;
        self.audit.message = saved.5;
        self.fuel_samples.rewind(saved.6);
        e
    }

    /// Drops the current instance, keeping what its audit needs.
    fn retire_live(&mut self) {
        if let Some(live) = self.live.take() {
            let s = live.store.data();
            self.audit.output_dropped_bytes += s.output_dropped;
            self.audit.peak_memory_bytes = self.audit.peak_memory_bytes.max(s.memory.peak as u64);
        }
    }
}

fn guest_limit_text(code: u8) -> &'static str {
    match code {
        abi::CODE_RECURSION_LIMIT => "hit the recursion limit (RecursionError, caught or not)",
        abi::CODE_MEMORY_ERROR => "hit the memory limit (MemoryError, caught or not)",
        _ => "switched off the guest's limit monitor",
    }
}

/// Marks the points (chunk indices `< ran`) during which a memory growth was refused.
fn mark_memory_denied(
    denied: &[u32],
    offset: usize,
    ran: usize,
    verdicts: &mut [Verdict],
    points: &[[f64; 3]],
    limits: &Limits,
    stop: &mut dyn FnMut(String),
) {
    for &k in denied {
        let k = k as usize;
        // The hook only records indices it accepted; checked again, never trusted.
        if k >= ran {
            continue;
        }
        let at = offset + k;
        if let (Some(v), Some(p)) = (verdicts.get_mut(at), points.get(at)) {
            *v = Verdict::Error(PointError::MemoryLimit);
            stop(format!(
                "point {at} {p:?}: asked for more than the {} MiB memory limit",
                limits.memory_bytes >> 20
            ));
        }
    }
}

/// How many points the load's translation check asks both tiers.
pub fn translation_probe_count() -> usize {
    translation_probes(None).len()
}

/// The translation check's points: a grid over the bounding box (or a default room
/// when there is none), scattered points inside it, and special values on each axis.
pub(crate) fn translation_probes(bbox: Option<[f64; 6]>) -> Vec<[f64; 3]> {
    let b = bbox.unwrap_or([-10.0, 10.0, -10.0, 10.0, -1.0, 3.0]);
    let at = |axis: usize, t: f64| b[2 * axis] + (b[2 * axis + 1] - b[2 * axis]) * t;
    let mut pts = Vec::new();
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                let t = |n: i32| f64::from(n) / 3.0;
                pts.push([at(0, t(i)), at(1, t(j)), at(2, t(k))]);
            }
        }
    }
    // A fixed low-discrepancy sequence: the same probes on every load.
    for n in 1..=64 {
        let t = f64::from(n);
        pts.push([
            at(0, (t * 0.618_033_988_749_895).fract()),
            at(1, (t * 0.754_877_666_246_693).fract()),
            at(2, (t * 0.569_840_290_998_053).fract()),
        ]);
    }
    let centre = [at(0, 0.5), at(1, 0.5), at(2, 0.5)];
    let special = [
        0.0,
        -0.0,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        1e308,
        -1e308,
        5e-324,
    ];
    for axis in 0..3 {
        for v in special {
            let mut p = centre;
            p[axis] = v;
            pts.push(p);
        }
    }
    for v in &special[..5] {
        pts.push([*v; 3]);
    }
    pts
}

/// When one call must end: its own deadline, cut to what is left of the predicate's
/// time budget over all its calls, and the words for whichever of the two binds.
#[derive(Clone)]
pub(crate) struct CallDeadline {
    pub(crate) at: Instant,
    budget_binds: bool,
    deadline: Duration,
    budget: Duration,
}

impl CallDeadline {
    pub(crate) fn new(limits: &Limits, spent: Duration, started: Instant) -> CallDeadline {
        let left = limits.predicate_time.saturating_sub(spent);
        CallDeadline {
            at: started + limits.deadline.min(left),
            budget_binds: left <= limits.deadline,
            deadline: limits.deadline,
            budget: limits.predicate_time,
        }
    }

    /// Why the call stopped after `i` of its `n` points.
    fn text(&self, i: usize, n: usize) -> String {
        self.text_for(i, n, "points")
    }

    /// Why the call stopped after `i` of its `n` points, boxes, ... (`what`).
    pub(crate) fn text_for(&self, i: usize, n: usize, what: &str) -> String {
        if self.budget_binds {
            format!(
                "the predicate's time budget of {:?} (all calls together) is used up after {i} of {n} {what}",
                self.budget
            )
        } else {
            format!(
                "the deadline of {:?} passed after {i} of {n} {what}",
                self.deadline
            )
        }
    }
}

pub(crate) fn outcome_of(kind: PointError) -> Outcome {
    match kind {
        PointError::OutOfFuel => Outcome::OutOfFuel,
        PointError::MemoryLimit => Outcome::MemoryLimit,
        PointError::Deadline => Outcome::Deadline,
        PointError::StackOverflow => Outcome::StackOverflow,
        _ => Outcome::Trap,
    }
}

/// The guest numbers points within a chunk; make its message name the batch index.
fn offset_message(msg: &str, offset: usize) -> String {
    if offset == 0 {
        return msg.to_owned();
    }
    if let Some(rest) = msg.strip_prefix("point ") {
        if let Some((num, tail)) = rest.split_once(' ') {
            if let Ok(k) = num.parse::<usize>() {
                return format!("point {} {tail}", k.saturating_add(offset));
            }
        }
    }
    msg.to_owned()
}

struct ChunkResult {
    codes: Vec<u8>,
    memory_denied: Vec<u32>,
    used: Vec<u64>,
    batch_left: u64,
    message: String,
}

struct ChunkTrap {
    codes: Vec<u8>,
    used: Vec<u64>,
    /// Points before `failed_at` during which a memory growth was refused.
    memory_denied: Vec<u32>,
    batch_left: u64,
    failed_at: usize,
    failed_fuel: u64,
    kind: PointError,
    message: String,
    /// The failure stops the whole batch (its fuel or deadline), not just one point.
    batch_wide: bool,
}

fn run_chunk(
    live: &mut Live,
    chunk: &[[f64; 3]],
    per_point: u64,
    batch_left: u64,
    ticks: u64,
) -> Result<ChunkResult, Box<ChunkTrap>> {
    let n = chunk.len();
    let mut bytes = Vec::with_capacity(n * 24);
    for p in chunk {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    let setup = (|| -> Result<()> {
        live.memory
            .write(&mut live.store, live.points_buf as usize, &bytes)?;
        live.memory
            .write(&mut live.store, live.out_buf as usize, &vec![0xFF; n])?;
        let budget = live
            .store
            .data_mut()
            .meter
            .start(per_point, batch_left, n as u32);
        live.store.set_fuel(budget)?;
        live.store.set_epoch_deadline(ticks);
        Ok(())
    })();
    if let Err(e) = setup {
        return Err(Box::new(ChunkTrap {
            codes: vec![],
            used: vec![],
            memory_denied: vec![],
            batch_left,
            failed_at: 0,
            failed_fuel: 0,
            kind: PointError::Trap,
            message: format!("host error: {e:#}"),
            batch_wide: true,
        }));
    }
    let result = live
        .eval
        .call(&mut live.store, (live.points_buf, n as u32, live.out_buf));
    let mut codes = vec![0xFFu8; n];
    let _ = live
        .memory
        .read(&live.store, live.out_buf as usize, &mut codes);
    let meter = &live.store.data().meter;
    let used = meter.used.clone();
    match result {
        Ok(_) => {
            let memory_denied = live.store.data().meter.memory_denied.clone();
            let batch_left = live.store.data().meter.batch_left;
            // A guest that returns without reporting every point broke the protocol.
            if live.store.data().meter.current != Some(n as u32) {
                let failed_at = live
                    .store
                    .data()
                    .meter
                    .current
                    .map_or(0, |c| c as usize)
                    .min(n);
                return Err(Box::new(ChunkTrap {
                    codes,
                    used,
                    memory_denied,
                    batch_left,
                    failed_at,
                    failed_fuel: 0,
                    kind: PointError::Trap,
                    message: "the guest returned without evaluating every point".into(),
                    batch_wide: false,
                }));
            }
            let message = read_message(live).unwrap_or_else(|e| format!("{e:#}"));
            Ok(ChunkResult {
                codes,
                memory_denied,
                used,
                batch_left,
                message,
            })
        }
        Err(err) => {
            let meter = &live.store.data().meter;
            let failed_at = meter.current.map(|c| c as usize).unwrap_or(0).min(n);
            let remaining = live.store.get_fuel().unwrap_or(0);
            let failed_fuel = meter.budget.saturating_sub(remaining);
            let batch_exhausted = meter.batch_exhausted;
            let short_budget = meter.budget < meter.per_point;
            let batch_left = meter.batch_left.saturating_sub(failed_fuel);
            let memory_denied = meter.memory_denied.clone();
            let (kind, msg) = classify_trap(&err, live.store.data());
            let batch_wide = batch_exhausted
                || kind == PointError::Deadline
                || (kind == PointError::OutOfFuel && short_budget);
            let msg = if kind == PointError::OutOfFuel {
                if batch_wide {
                    "the batch's fuel budget is used up".to_owned()
                } else {
                    format!("used up its fuel budget of {} per point", meter.per_point)
                }
            } else {
                msg
            };
            Err(Box::new(ChunkTrap {
                codes,
                used,
                memory_denied,
                batch_left,
                failed_at,
                failed_fuel,
                kind,
                message: msg,
                batch_wide,
            }))
        }
    }
}

/// Maps a wasm-level failure to what the user should hear.
pub(crate) fn classify_trap(err: &wasmtime::Error, state: &HostState) -> (PointError, String) {
    if err.downcast_ref::<BatchFuelExhausted>().is_some() {
        return (
            PointError::OutOfFuel,
            "the batch's fuel budget is used up".into(),
        );
    }
    if let Some(p) = err.downcast_ref::<GuestProtocol>() {
        return (PointError::Trap, p.to_string());
    }
    if let Some(exit) = err.downcast_ref::<GuestExit>() {
        return (PointError::Trap, exit.to_string());
    }
    let trap = err.downcast_ref::<Trap>().copied();
    let stderr = String::from_utf8_lossy(&state.output).trim().to_owned();
    match trap {
        Some(Trap::OutOfFuel) => (PointError::OutOfFuel, "out of fuel".into()),
        Some(Trap::Interrupt) => (
            PointError::Deadline,
            "the wall-clock deadline passed".into(),
        ),
        Some(Trap::StackOverflow) => (
            PointError::StackOverflow,
            "the wasm stack overflowed (deep recursion?)".into(),
        ),
        _ if state.memory.denied => (
            PointError::MemoryLimit,
            format!(
                "the guest hit its memory limit of {} MiB{}",
                state.memory.limit >> 20,
                if stderr.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", tail(&stderr, 200))
                }
            ),
        ),
        Some(t) => (
            PointError::Trap,
            format!(
                "wasm trap: {t}{}",
                if stderr.is_empty() {
                    String::new()
                } else {
                    format!(" (guest said: {})", tail(&stderr, 300))
                }
            ),
        ),
        None => (PointError::Trap, format!("{err:#}")),
    }
}

fn tail(s: &str, max: usize) -> &str {
    if s.len() <= max {
        return s;
    }
    let mut start = s.len() - max;
    while !s.is_char_boundary(start) {
        start += 1;
    }
    &s[start..]
}

/// The guest's current message, bounds-checked and capped before anything is allocated.
fn read_message(live: &mut Live) -> Result<String> {
    let ptr = live.msg_ptr.call(&mut live.store, ())?;
    let len = live.msg_len.call(&mut live.store, ())?;
    if len as usize > abi::MAX_MESSAGE {
        return Err(GuestProtocol(format!(
            "a message of {len} bytes (the cap is {})",
            abi::MAX_MESSAGE
        ))
        .into());
    }
    let data = live.memory.data(&live.store);
    let range = guest_range(ptr, len as u64, data.len())?;
    Ok(String::from_utf8_lossy(&data[range]).into_owned())
}

/// Makes a fresh instance and loads `source` into it within `budget`, charging `audit`.
fn instantiate_and_load(
    sandbox: &Sandbox,
    source: &str,
    object: Option<&str>,
    audit: &mut Audit,
    budget: &LoadBudget,
) -> Result<(Live, LoadInfo), (Outcome, String)> {
    let inner = &sandbox.inner;
    let now = Instant::now();
    if now >= budget.deadline {
        return Err((
            Outcome::Deadline,
            "the deadline passed before loading".into(),
        ));
    }
    let mut store = inner
        .fresh_store()
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    store.set_epoch_deadline(ticks_until(budget.deadline));
    store
        .set_fuel(budget.fuel)
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    let fuel = budget.fuel;
    let spent = move |store: &Store<HostState>| fuel.saturating_sub(store.get_fuel().unwrap_or(0));
    let fail = |e: wasmtime::Error, store: &Store<HostState>| -> (Outcome, String) {
        let (kind, msg) = classify_trap(&e, store.data());
        (outcome_of(kind), format!("while loading: {msg}"))
    };
    audit.instances += 1;
    let instance = inner
        .pre
        .instantiate(&mut store)
        .map_err(|e| fail(e, &store))?;
    let get = |store: &mut Store<HostState>, name: &str| {
        instance
            .get_func(&mut *store, name)
            .ok_or_else(|| (Outcome::Trap, format!("the guest has no export {name}")))
    };
    let alloc = get(&mut store, "stpr_alloc")?
        .typed::<u32, u32>(&store)
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    let load = get(&mut store, "stpr_load")?
        .typed::<(u32, u32, u32, u32), i32>(&store)
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    let bbox = get(&mut store, "stpr_bbox")?
        .typed::<u32, i32>(&store)
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    let eval = get(&mut store, "stpr_eval")?
        .typed::<(u32, u32, u32), u32>(&store)
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    let msg_ptr = get(&mut store, "stpr_msg_ptr")?
        .typed::<(), u32>(&store)
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    let msg_len = get(&mut store, "stpr_msg_len")?
        .typed::<(), u32>(&store)
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    let memory = instance
        .get_memory(&mut store, "memory")
        .ok_or_else(|| (Outcome::Trap, "the guest exports no memory".to_owned()))?;

    let object = object.unwrap_or("");
    let len32 = |len: usize| {
        u32::try_from(len).map_err(|_| wasmtime::Error::msg("the predicate source is over 4 GiB"))
    };
    let step = (|| -> Result<(i32, u32, u32)> {
        let src_ptr = alloc.call(&mut store, len32(source.len())?)?;
        memory.write(&mut store, src_ptr as usize, source.as_bytes())?;
        let obj_ptr = alloc.call(&mut store, len32(object.len().max(1))?)?;
        memory.write(&mut store, obj_ptr as usize, object.as_bytes())?;
        let points_buf = alloc.call(&mut store, (CHUNK * 24) as u32)?;
        let out_buf = alloc.call(&mut store, CHUNK as u32)?;
        let status = load.call(
            &mut store,
            (src_ptr, len32(source.len())?, obj_ptr, len32(object.len())?),
        )?;
        Ok((status, points_buf, out_buf))
    })();
    let (status, points_buf, out_buf) = match step {
        Ok(v) => v,
        Err(e) => {
            let r = fail(e, &store);
            audit.load_fuel += spent(&store);
            return Err(r);
        }
    };
    let mut live = Live {
        store,
        memory,
        eval,
        msg_ptr,
        msg_len,
        points_buf,
        out_buf,
        used: false,
    };
    let message = read_message(&mut live).map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    if status != 0 {
        audit.load_fuel += spent(&live.store);
        return Err((Outcome::LoadError, message));
    }
    // A refused growth during the module body: its results rest on a caught MemoryError.
    if live.store.data().memory.denied {
        audit.load_fuel += spent(&live.store);
        return Err((
            Outcome::MemoryLimit,
            format!(
                "while loading: the module body asked for more than the {} MiB memory limit",
                inner.limits.memory_bytes >> 20
            ),
        ));
    }
    // The reply is "<predicate>\n<bbox or empty>". The guest refuses names with
    // control characters; the host checks the shape again rather than trust it.
    let fields: Vec<&str> = message.split('\n').collect();
    let (function, bbox_function) = match fields.as_slice() {
        [f, b]
            if f.starts_with("is_in_constraints_")
                && !has_unsafe_char(f)
                && !has_unsafe_char(b) =>
        {
            (f.to_string(), (!b.is_empty()).then(|| b.to_string()))
        }
        _ => {
            return Err((
                Outcome::Trap,
                format!(
                    "the guest's load reply is malformed: {}",
                    crate::escape_for_terminal(&message)
                ),
            ))
        }
    };
    let mut info = LoadInfo {
        function,
        bbox_function,
        bbox: None,
        bbox_error: None,
    };
    if info.bbox_function.is_some() {
        let out = live.points_buf;
        match bbox.call(&mut live.store, out) {
            Ok(1) => {
                let mut b = [0u8; 48];
                live.memory
                    .read(&live.store, out as usize, &mut b)
                    .map_err(|e| (Outcome::Trap, format!("{e}")))?;
                let mut v = [0.0; 6];
                for (k, c) in b.chunks_exact(8).enumerate() {
                    let mut word = [0u8; 8];
                    word.copy_from_slice(c);
                    v[k] = f64::from_le_bytes(word);
                }
                match check_bbox(&v) {
                    Ok(()) => info.bbox = Some(v),
                    Err(e) => info.bbox_error = Some(e),
                }
            }
            Ok(_) => {
                info.bbox_error = Some(read_message(&mut live).unwrap_or_else(|e| format!("{e:#}")))
            }
            Err(e) => {
                let r = fail(e, &live.store);
                audit.load_fuel += spent(&live.store);
                return Err((
                    r.0,
                    format!(
                        "{} (in {})",
                        r.1,
                        info.bbox_function.as_deref().unwrap_or("?")
                    ),
                ));
            }
        }
    }
    audit.load_fuel += spent(&live.store);
    audit.peak_memory_bytes = audit
        .peak_memory_bytes
        .max(live.store.data().memory.peak as u64);
    Ok((live, info))
}

/// What [`lower_and_compile`] made (`Err`: why the predicate stays interpreted), the
/// load fuel its guest used, and how long it took.
struct Lowered {
    compiled: std::result::Result<Arc<CompiledPredicate>, String>,
    fuel: u64,
    took: Duration,
}

/// The compiled tier's first half: the interval guest lowers the source to IR in a
/// fresh instance (it parses it with the parser RustPython compiles it with; the host
/// never parses predicate text), the host compiles the IR (or finds it compiled
/// already). Either step is skipped once `refused` says the interpreted load failed.
fn lower_and_compile(
    sandbox: &Sandbox,
    source: &str,
    object: Option<&str>,
    budget: &LoadBudget,
    refused: &AtomicBool,
    translation: Option<&[u8]>,
) -> Lowered {
    let t0 = Instant::now();
    let mut fuel = 0;
    let go_on = || {
        if refused.load(Ordering::Relaxed) {
            Err("the interpreted load failed".to_owned())
        } else {
            Ok(())
        }
    };
    // The compile is the load's too: not started past its deadline, and not kept if
    // it ended past it (the operator cap keeps one compile short).
    let in_time = |what: &str| {
        if Instant::now() >= budget.deadline {
            Err(format!("the load's deadline passed {what}"))
        } else {
            Ok(())
        }
    };
    let compiled = go_on()
        .and_then(|()| match translation {
            Some(ir) => Ok(ir.to_vec()),
            None => lower_in_guest(sandbox, source, object.unwrap_or(""), &mut fuel, budget),
        })
        .and_then(|ir| {
            go_on()?;
            in_time("before compiling")?;
            let left = budget.deadline.saturating_duration_since(Instant::now());
            let cap = u64::try_from(left.as_nanos()).unwrap_or(u64::MAX)
                / crate::compiled::COMPILE_NANOS_PER_OPERATOR;
            let c = compile_ir(sandbox, &ir, Passes::Scalar, cap)?;
            in_time("while compiling")?;
            Ok(c)
        });
    Lowered {
        compiled,
        fuel,
        took: t0.elapsed(),
    }
}

fn compile_ir(
    sandbox: &Sandbox,
    ir: &[u8],
    passes: Passes,
    max_operators: u64,
) -> std::result::Result<Arc<CompiledPredicate>, String> {
    let inner = &sandbox.inner;
    use sha2::Digest;
    let key = (Sha256::digest(ir).into(), passes);
    let cached = inner
        .compiled_cache
        .lock()
        .ok()
        .and_then(|c| c.get(&key).cloned());
    let compiled = match cached {
        Some(c) => c,
        None => {
            let c = Arc::new(
                crate::compiled::compile_within(
                    &inner.engine,
                    &inner.fast_engine,
                    ir,
                    passes,
                    max_operators,
                )
                .map_err(|e| format!("the guest's IR was refused: {e}"))?,
            );
            if let Ok(mut cache) = inner.compiled_cache.lock() {
                // A bound on what the cache can hold: clear it rather than grow.
                if cache.len() >= 1024 {
                    cache.clear();
                }
                cache.insert(key, c.clone());
            }
            c
        }
    };
    Ok(compiled)
}

impl Predicate {
    /// Swaps in the module with the two-lane pass (`compiled::Passes::Paired`) once the
    /// predicate has answered [`PAIRING_POINTS`] points, if it allows one. Loads
    /// compile the one-point pass only: most predicates answer a plan's box queries
    /// and few points, and the two-lane pass costs about a load's worth of Cranelift
    /// time. Compiled from the same validated IR; the new module's fuel bound is
    /// checked as at the load. If anything fails the predicate keeps its module.
    /// The compile is part of the call that makes it (its deadline, the predicate's
    /// time budget, the audit's wall time), and it is not started with less than
    /// [`PAIRING_HEADROOM`] left of that budget or of a call's deadline, so a tight
    /// limit is never what this spends.
    fn pair_when_worth_it(&mut self) {
        let Some(c) = &self.compiled else { return };
        if !c.pairable || c.paired || self.pairing_tried || self.audit.points < PAIRING_POINTS {
            return;
        }
        let limits = &self.sandbox.inner.limits;
        let left = limits.predicate_time.saturating_sub(self.spent);
        if left.min(limits.deadline) < PAIRING_HEADROOM {
            return;
        }
        self.pairing_tried = true;
        let fuel_cap = limits.fuel_per_point;
        let cap = crate::compiled::MAX_COMPILED_OPERATORS;
        if let Ok(paired) = compile_ir(&self.sandbox, &c.ir, Passes::Paired, cap) {
            if paired.point_fuel_bound <= fuel_cap {
                self.compiled = Some(paired);
                // The next call instantiates the new module.
                self.compiled_live = None;
            }
        }
    }
}

/// Points a compiled predicate answers before it gets the two-lane pass: a second
/// compile (~5 ms) is then no more than the time already spent at ~20 ns a point
/// (the rent-or-buy rule: at most twice the best choice made knowing the future).
pub const PAIRING_POINTS: u64 = 250_000;

/// Least time left (of the predicate's budget and of a call's deadline) for the
/// two-lane compile to be started: 200 times what it takes.
const PAIRING_HEADROOM: Duration = Duration::from_secs(1);

/// The compiled tier's second half: the compiled module must be the predicate the
/// interpreter loaded, within the limits.
fn check_compiled(
    sandbox: &Sandbox,
    compiled: Arc<CompiledPredicate>,
    info: &LoadInfo,
) -> std::result::Result<Arc<CompiledPredicate>, String> {
    let inner = &sandbox.inner;
    if compiled.point_fuel_bound > inner.limits.fuel_per_point {
        return Err(format!(
            "a compiled point could use up to {} fuel, over the limit of {} per point",
            compiled.point_fuel_bound, inner.limits.fuel_per_point
        ));
    }
    if format!("{PREDICATE_PREFIX}{}", compiled.object) != info.function {
        return Err(format!(
            "the compiled predicate is {PREDICATE_PREFIX}{} but the interpreter loaded {}",
            compiled.object, info.function
        ));
    }
    compiled_bbox_matches(sandbox, &compiled, info)?;
    Ok(compiled)
}

const PREDICATE_PREFIX: &str = "is_in_constraints_";

/// The interval guest's `stpr_lower_ir` on a fresh instance of its own (a trap there
/// costs nothing but the compiled tier). Its fuel (added to `load_fuel`) counts as
/// load fuel. That guest has no interpreter: an instance of the Python guest, only to
/// parse, was most of a load's critical path.
fn lower_in_guest(
    sandbox: &Sandbox,
    source: &str,
    object: &str,
    load_fuel: &mut u64,
    budget: &LoadBudget,
) -> std::result::Result<Vec<u8>, String> {
    let inner = &sandbox.inner;
    let now = Instant::now();
    if now >= budget.deadline {
        return Err("the load's deadline passed before lowering".into());
    }
    let mut store = inner.fresh_store().map_err(|e| format!("{e:#}"))?;
    store.set_epoch_deadline(ticks_until(budget.deadline));
    store.set_fuel(budget.fuel).map_err(|e| format!("{e:#}"))?;
    // Not counted in `audit.instances`: that counts instances that ran predicate code.
    let result = (|| -> Result<(i32, Vec<u8>)> {
        let module = inner.interval_module().map_err(wasmtime::Error::msg)?;
        let instance = module.pre.instantiate(&mut store)?;
        let alloc = instance.get_typed_func::<u32, u32>(&mut store, "stpr_alloc")?;
        let lower = instance
            .get_typed_func::<(u32, u32, u32, u32), i32>(&mut store, "stpr_lower_ir")
            .map_err(|_| wasmtime::Error::msg("the interval guest has no stpr_lower_ir export"))?;
        let msg_ptr = instance.get_typed_func::<(), u32>(&mut store, "stpr_msg_ptr")?;
        let msg_len = instance.get_typed_func::<(), u32>(&mut store, "stpr_msg_len")?;
        let memory = instance
            .get_memory(&mut store, "memory")
            .ok_or_else(|| wasmtime::Error::msg("the guest exports no memory"))?;
        let len32 = |len: usize| {
            u32::try_from(len).map_err(|_| wasmtime::Error::msg("the source is over 4 GiB"))
        };
        let src = alloc.call(&mut store, len32(source.len())?)?;
        memory.write(&mut store, src as usize, source.as_bytes())?;
        let obj = alloc.call(&mut store, len32(object.len().max(1))?)?;
        memory.write(&mut store, obj as usize, object.as_bytes())?;
        let status = lower.call(
            &mut store,
            (src, len32(source.len())?, obj, len32(object.len())?),
        )?;
        let ptr = msg_ptr.call(&mut store, ())?;
        let len = msg_len.call(&mut store, ())? as usize;
        // Checked before anything is copied: the IR is untrusted guest output.
        let cap = if status == 0 {
            crate::compiled::MAX_IR_BYTES
        } else {
            abi::MAX_MESSAGE
        };
        if len > cap {
            return Err(GuestProtocol(format!(
                "a lowering reply of {len} bytes (the cap is {cap})"
            ))
            .into());
        }
        let data = memory.data(&store);
        let range = guest_range(ptr, len as u64, data.len())?;
        Ok((status, data[range].to_vec()))
    })();
    *load_fuel += budget.fuel.saturating_sub(store.get_fuel().unwrap_or(0));
    match result {
        Ok((0, ir)) => Ok(ir),
        Ok((_, msg)) => {
            let msg = String::from_utf8_lossy(&msg);
            let text = match msg.split_once(':') {
                Some((line, why)) if line.parse::<u32>().is_ok_and(|l| l > 0) => {
                    format!("line {line}: {why}")
                }
                Some((_, why)) => why.to_owned(),
                None => msg.into_owned(),
            };
            Err(crate::escape_for_terminal(&text).into_owned())
        }
        Err(e) => {
            let (_, msg) = classify_trap(&e, store.data());
            Err(format!("lowering in the interval guest failed: {msg}"))
        }
    }
}

/// The compiled module's bounding box must be the interpreted one, to the bit.
fn compiled_bbox_matches(
    sandbox: &Sandbox,
    compiled: &CompiledPredicate,
    info: &LoadInfo,
) -> std::result::Result<(), String> {
    let inner = &sandbox.inner;
    let got = (|| -> Result<_> {
        let (mut store, linker) = inner.compiled_store(compiled)?;
        let instance = compiled.instantiate(&mut store, linker)?;
        instance.bbox(&mut store)
    })()
    .map_err(|e| format!("the compiled bounding-box function failed: {e:#}"))?;
    let bits = |b: &[f64; 6]| b.map(f64::to_bits);
    let same = match (&got, info.bbox_function.is_some()) {
        (Ok(None), false) => true,
        (Ok(Some(v)), true) => match (check_bbox(v), &info.bbox) {
            (Ok(()), Some(want)) => bits(v) == bits(want),
            (Err(_), None) => info.bbox_error.is_some(),
            _ => false,
        },
        (Err(()), true) => info.bbox_error.is_some(),
        _ => false,
    };
    if same {
        Ok(())
    } else {
        Err(format!(
            "the compiled bounding box ({got:?}) differs from the interpreted one ({:?}{})",
            info.bbox,
            info.bbox_error
                .as_deref()
                .map(|e| format!(", {e}"))
                .unwrap_or_default()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SandboxOptions;

    fn sandbox(limits: Limits) -> Sandbox {
        let dir =
            std::env::temp_dir().join(format!("stpr-unit-cache-{}", unsafe { libc::geteuid() }));
        Sandbox::with_options(SandboxOptions {
            limits,
            cache_dir: Some(dir),
            tier: crate::Tier::Auto,
        })
        .unwrap()
    }

    /// Without the post-load snapshot every new instance loads the source again: those
    /// reloads must come out of the call's deadline and the batch's fuel (they used to
    /// get a fresh deadline and the full load fuel each).
    #[test]
    fn reloads_share_the_call_deadline_and_the_batch_fuel() {
        let src = "n = 0\nfor i in range(3000000):\n    n += i\ndef is_in_constraints_o(x, y, z):\n    while True:\n        pass\n";
        let generous = Limits {
            fuel_per_point: 20_000_000,
            fuel_per_batch: u64::MAX / 2,
            fuel_load: u64::MAX / 4,
            deadline: Duration::from_secs(60),
            max_traps_per_batch: 32,
            ..Limits::default()
        };
        // The sandbox is built before the clock starts: on a cold artifact cache that
        // compiles the guest, which must not count as a load.
        let warm = sandbox(generous.clone());
        let t = Instant::now();
        drop(warm.load(src, None).unwrap());
        let one_load = t.elapsed();
        let deadline = one_load * 4 / 3;
        // The load itself has only 4/3 of a load's time: on a busy machine, try again.
        let sb = sandbox(Limits {
            deadline,
            ..generous
        });
        let mut p = (0..5)
            .find_map(|_| sb.load(src, None).ok())
            .expect("the calibrated load never fit its deadline");
        p.pristine = Snapshot::Off;
        let started = Instant::now();
        let e = p.evaluate(&[[0.0; 3]; 40]);
        let took = started.elapsed();
        assert!(
            // Slack for the epoch tick and a loaded machine; one extra reload (the bug this
            // guards against) costs most of a load, well beyond it.
            took < deadline + (deadline / 4).max(Duration::from_millis(300)),
            "one call took {took:?} with a deadline of {deadline:?} (one load: {one_load:?})"
        );
        assert!(
            e.verdicts.contains(&Verdict::Error(PointError::Deadline)),
            "{:?}",
            e.verdicts
        );

        // Fuel: each reload burns ~300 M in the module body; the batch has 400 M.
        let mut p = sandbox(Limits {
            fuel_per_point: 5_000_000,
            fuel_per_batch: 400_000_000,
            fuel_load: u64::MAX / 4,
            deadline: Duration::from_secs(60),
            max_traps_per_batch: 32,
            ..Limits::default()
        })
        .load(src, None)
        .unwrap();
        p.pristine = Snapshot::Off;
        let before = p.audit();
        let e = p.evaluate(&[[0.0; 3]; 32]);
        let a = p.audit();
        let spent = (a.load_fuel - before.load_fuel) + a.fuel.total;
        assert!(
            spent <= 400_000_000,
            "one call burnt {spent} fuel with a batch of 400 M"
        );
        assert_eq!(e.outcome, Outcome::OutOfFuel);
        assert!(
            e.count(|v| *v == Verdict::Error(PointError::NotRun)) > 0,
            "the batch never stopped"
        );
    }

    #[test]
    fn a_kept_load_runs_no_guest_code_and_answers_as_the_first() {
        let src = "def is_in_constraints_o(x, y, z):\n    return 1.0 / x > 0.5\ndef get_bounding_box_o():\n    return (0, 1, 0, 1, 0, 1)\n";
        let sb = sandbox(Limits::default());
        let mut first = sb.load(src, Some("o")).unwrap();
        assert_eq!(first.tier(), TierUsed::Compiled);
        let mut kept = sb.load(src, Some("o")).unwrap();
        assert!(
            first.live.is_some() && kept.live.is_none(),
            "the second load ran the guest"
        );
        assert_eq!(kept.info(), first.info());
        assert_eq!(kept.audit().load_fuel, first.audit().load_fuel);
        assert!(kept.audit().load_fuel > 0);
        // The error's explanation comes from the interpreted tier: a real load for the
        // kept one, whose snapshot is taken from it.
        let pts = [
            [0.0, 0.5, 0.5],
            [1.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [0.25, 0.0, 0.0],
        ];
        let (a, b) = (first.evaluate(&pts), kept.evaluate(&pts));
        assert_eq!(a.verdicts, b.verdicts);
        assert_eq!(a.message, b.message);
        assert!(
            a.message.as_deref().unwrap_or("").contains("ZeroDivision"),
            "{:?}",
            a.message
        );
        assert!(matches!(kept.pristine, Snapshot::Taken(_)));
        assert_eq!(kept.evaluate(&pts).verdicts, a.verdicts);
        // Another tier, another source or another object is another load.
        let other = sb
            .load_with_tier(src, Some("o"), Tier::Interpreted)
            .unwrap();
        assert!(other.live.is_some());
        let other = sb.load(&src.replace("0.5", "0.25"), Some("o")).unwrap();
        assert!(other.live.is_some());
        assert!(sb.load(src, Some("p")).is_err());
    }

    #[test]
    fn a_restored_instance_answers_like_a_reloaded_one() {
        let src = "import math\nT = [math.sin(i) for i in range(5000)]\nC = [0]\ndef is_in_constraints_o(x, y, z):\n    C[0] += 1\n    return T[int(abs(x)) % 5000] > 0 and C[0] < 15\n";
        let pts: Vec<[f64; 3]> = (0..20).map(|i| [i as f64 * 37.0, 0.0, 0.0]).collect();
        let mut restored = sandbox(Limits::default()).load(src, None).unwrap();
        assert!(matches!(&restored.pristine, Snapshot::Taken(p) if !p.pages.is_empty()));
        let mut reloaded = sandbox(Limits::default()).load(src, None).unwrap();
        reloaded.pristine = Snapshot::Off;
        let first = restored.evaluate(&pts).verdicts;
        for _ in 0..3 {
            assert_eq!(restored.evaluate(&pts).verdicts, first);
            assert_eq!(reloaded.evaluate(&pts).verdicts, first);
        }
        assert!(first.contains(&Verdict::Allowed) && first.contains(&Verdict::Forbidden));
    }

    #[test]
    fn the_host_refuses_boxes_the_guest_should_have() {
        assert!(check_bbox(&[-1.0, 1.0, 0.0, 0.0, -2.0, 3.0]).is_ok());
        let span = check_bbox(&[-1e308, 1e308, 0.0, 1.0, 0.0, 1.0]).unwrap_err();
        assert!(span.contains("span must be finite"), "{span}");
        let nan = check_bbox(&[0.0, 1.0, f64::NAN, 1.0, 0.0, 1.0]).unwrap_err();
        assert!(nan.contains("ymin = NaN is not finite"), "{nan}");
        let inf = check_bbox(&[0.0, 1.0, 0.0, 1.0, 0.0, f64::INFINITY]).unwrap_err();
        assert!(inf.contains("zmax"), "{inf}");
        let order = check_bbox(&[2.0, 1.0, 0.0, 1.0, 0.0, 1.0]).unwrap_err();
        assert!(order.contains("xmin = 2 is above xmax = 1"), "{order}");
    }

    #[test]
    fn the_worker_thread_has_room_for_the_wasm_stack() {
        let limits = Limits::default();
        // Use more native stack than a default 2 MiB thread has: only fine on ours.
        let depth = on_guest_stack(&limits, || {
            fn burn(n: usize) -> usize {
                let pad = std::hint::black_box([0u8; 1024]);
                if n == 0 {
                    pad[0] as usize
                } else {
                    burn(n - 1) + pad[1] as usize + 1
                }
            }
            burn((limits.max_wasm_stack + (1 << 20)) / 1024)
        })
        .unwrap();
        assert!(depth > 2048);
    }
}
