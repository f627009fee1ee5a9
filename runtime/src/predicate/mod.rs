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

mod batch;
mod call_limits;
mod compiled_calls;
mod instance;
mod interpreted;
mod load;
mod translation;

use batch::*;
use call_limits::*;
pub(crate) use call_limits::{on_guest_stack, outcome_of};
use compiled_calls::*;
use instance::*;
pub(crate) use interpreted::classify_trap;
pub use translation::translation_probe_count;

/// Points handed to the guest per call: bounds the guest-side buffers.
const CHUNK: usize = 4096;

/// Native stack for the host's own frames around and under the wasm (wasmtime's entry
/// and exit, libcalls, host stubs), on top of `Limits::max_wasm_stack`.
const HOST_STACK_HEADROOM: usize = 4 << 20;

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

    /// Drops the current instance, keeping what its audit needs.
    fn retire_live(&mut self) {
        if let Some(live) = self.live.take() {
            let s = live.store.data();
            self.audit.output_dropped_bytes += s.output_dropped;
            self.audit.peak_memory_bytes = self.audit.peak_memory_bytes.max(s.memory.peak as u64);
        }
    }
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

/// What [`lower_and_compile`] made (`Err`: why the predicate stays interpreted), the
/// load fuel its guest used, and how long it took.
struct Lowered {
    compiled: std::result::Result<Arc<CompiledPredicate>, String>,
    fuel: u64,
    took: Duration,
}

/// Points a compiled predicate answers before it gets the two-lane pass: a second
/// compile (~5 ms) is then no more than the time already spent at ~20 ns a point
/// (the rent-or-buy rule: at most twice the best choice made knowing the future).
pub const PAIRING_POINTS: u64 = 250_000;

/// Least time left (of the predicate's budget and of a call's deadline) for the
/// two-lane compile to be started: 200 times what it takes.
const PAIRING_HEADROOM: Duration = Duration::from_secs(1);

use crate::verdict::abi::PREDICATE_PREFIX;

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

    /// A call's deadline covers the new instances it makes after traps: restored from
    /// the post-load image, or without one loaded again from the source (those reloads
    /// used to get a fresh deadline and the full load fuel each). The call is made short
    /// through what is left of the predicate's time budget (`spent`): the load itself
    /// has a generous deadline, and what the call did shows in its verdicts and fuel.
    #[test]
    fn new_instances_after_traps_come_out_of_the_call_deadline() {
        let limits = Limits {
            fuel_per_point: 1_000_000,
            fuel_per_batch: u64::MAX / 2,
            fuel_load: u64::MAX / 4,
            deadline: Duration::from_secs(60),
            predicate_time: Duration::from_secs(600),
            max_traps_per_batch: 1_000_000,
            ..Limits::default()
        };
        let call = Duration::from_millis(200);
        let sb = sandbox(limits.clone());
        let deadline_errors =
            |v: &[Verdict]| v.iter().all(|v| *v == Verdict::Error(PointError::Deadline));

        // Reloads: a module body that takes over a second (~10 G fuel), a point that
        // traps within a millisecond. The first point traps on the load's own
        // instance; the reload after it meets the deadline and must stop there, short
        // of a whole load (a load's fuel is the same every time: the reload's tells
        // how far it got).
        let src = "n = 0\nfor i in range(3000000):\n    n += i\ndef is_in_constraints_o(x, y, z):\n    while True:\n        pass\n";
        let mut p = sb.load_with_tier(src, None, Tier::Interpreted).unwrap();
        p.pristine = Snapshot::Off;
        let one_load = p.audit().load_fuel;
        p.spent = limits.predicate_time - call;
        let e = p.evaluate(&[[0.0; 3]; 40]);
        assert_eq!(e.verdicts[0], Verdict::Error(PointError::OutOfFuel));
        assert!(deadline_errors(&e.verdicts[1..]), "{:?}", e.verdicts);
        let reload = p.audit().load_fuel - one_load;
        assert!(
            reload > 0 && reload < one_load,
            "the reload used {reload} fuel, a whole load {one_load}: the deadline did not stop it"
        );

        // Restores: cheap, after points that trap within a millisecond, so far more
        // points than fit in the call: the deadline, not the trap cap or the end of
        // the batch, ends it.
        let src = "def is_in_constraints_o(x, y, z):\n    while True:\n        pass\n";
        let mut p = sb.load_with_tier(src, None, Tier::Interpreted).unwrap();
        assert!(matches!(p.pristine, Snapshot::Taken(_)));
        p.spent = limits.predicate_time - call;
        let n = 20_000;
        let e = p.evaluate(&vec![[0.0; 3]; n]);
        let traps = e.count(|v| *v == Verdict::Error(PointError::OutOfFuel));
        assert!(traps > 0 && traps < n, "{traps} of {n} points trapped");
        assert!(
            e.verdicts[..traps]
                .iter()
                .all(|v| *v == Verdict::Error(PointError::OutOfFuel))
                && deadline_errors(&e.verdicts[traps..]),
            "{:?}",
            e.verdicts
        );
        assert!(e.fuel[traps + 1..].iter().all(|&f| f == 0));
    }

    /// Without the post-load snapshot every new instance loads the source again: those
    /// reloads must come out of the batch's fuel (they used to get the full load fuel
    /// each).
    #[test]
    fn reloads_share_the_batch_fuel() {
        let src = "n = 0\nfor i in range(3000000):\n    n += i\ndef is_in_constraints_o(x, y, z):\n    while True:\n        pass\n";
        // Each reload would burn ~10 G in the module body; the batch has 400 M.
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
