//! The sandbox: one wasmtime engine and the compiled guest, from which every predicate
//! gets a fresh instance of its own.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Result;
use wasmtime::error::Context as _;
use wasmtime::{Config, Engine, InstancePre, Linker, Module, OperatorCost, OptLevel};

use crate::cache::{cache_key, default_cache_dir, ArtifactCache, Lookup};
use crate::compiled::CompiledPredicate;
use crate::host::{define_imports, HostState};
use crate::interval::IntervalModule;
use crate::limits::Limits;
use crate::predicate::{Predicate, Rejected};
use crate::tier::Tier;
use std::collections::HashMap;
use std::sync::Mutex;

/// The guest module, built by build.rs from ../guest-sdk.
pub static GUEST_WASM: &[u8] = include_bytes!(env!("STPR_GUEST_WASM_PATH"));
/// sha256 of [`GUEST_WASM`] (hex), taken by build.rs.
pub(crate) const GUEST_WASM_SHA256: &str = env!("STPR_GUEST_WASM_SHA256");

/// How often the deadline clock ticks.
pub(crate) const EPOCH_TICK: Duration = Duration::from_millis(1);

/// Epoch ticks in `d` (at least one): what `Store::set_epoch_deadline` takes.
pub(crate) fn ticks_for(d: Duration) -> u64 {
    (d.as_micros() / EPOCH_TICK.as_micros()).max(1) as u64
}

/// Epoch ticks from now until `deadline` (at least one).
pub(crate) fn ticks_until(deadline: Instant) -> u64 {
    ticks_for(deadline.saturating_duration_since(Instant::now()))
}

/// Where the compiled guest came from when the sandbox was made.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ModuleOrigin {
    /// Loaded from the on-disk cache.
    Cached(PathBuf),
    /// Pre-initialised and compiled now (and stored in the cache if there is one).
    Compiled,
}

/// How to build a [`Sandbox`].
#[derive(Clone, Debug)]
pub struct SandboxOptions {
    /// Limits every predicate of this sandbox runs under.
    pub limits: Limits,
    /// Artifact cache directory; `None` compiles every time.
    pub cache_dir: Option<PathBuf>,
    /// The tier [`Sandbox::load`] asks for ([`Sandbox::load_with_tier`] overrides it).
    pub tier: Tier,
}

impl Default for SandboxOptions {
    fn default() -> Self {
        SandboxOptions {
            limits: Limits::default(),
            cache_dir: default_cache_dir(),
            tier: Tier::Auto,
        }
    }
}

/// The engine configuration every sandbox uses (its hash is part of the cache key).
pub(crate) fn engine_config(limits: &Limits) -> Config {
    let mut config = Config::new();
    // Bulk memory operations are charged per byte (and growth per page), so fuel
    // tracks time even for a predicate that only copies memory around.
    let mut cost = OperatorCost::new();
    cost.variable.memory_copy_per_byte = 1;
    cost.variable.memory_fill_per_byte = 1;
    cost.variable.memory_init_per_byte = 1;
    cost.variable.memory_grow_per_page = 1;
    cost.variable.table_copy_per_element = 1;
    cost.variable.table_fill_per_element = 1;
    cost.variable.table_init_per_element = 1;
    cost.variable.table_grow_per_element = 1;
    config
        .consume_fuel(true)
        .operator_cost(cost)
        .epoch_interruption(true)
        .max_wasm_stack(limits.max_wasm_stack)
        // Same NaN bits on every CPU: answers must not depend on the machine.
        .cranelift_nan_canonicalization(true)
        .cranelift_opt_level(OptLevel::Speed)
        .parallel_compilation(true);
    config
}

/// The engine of compiled predicate modules that cannot observe a NaN's bits: the
/// same configuration without NaN canonicalisation, which costs a compare and a
/// select after every float operation (2.5x on the fireplace predicate). What a NaN's
/// sign or payload is never shows in such a module's answers (see
/// `compiled::observes_nan_bits`); a module that could see it runs on the canonical
/// engine.
pub(crate) fn fast_engine_config(limits: &Limits) -> Config {
    let mut config = engine_config(limits);
    config.cranelift_nan_canonicalization(false);
    config
}

/// Builds `module`'s copy-on-write memory image now rather than at its first instance.
/// On Linux the image of a module compiled in this process is a memfd, and the kernel
/// can refuse to seal one for a moment (EBUSY while freshly written pages are still
/// referenced: seen once in a CI run, as "cannot add seals to the memfd", failing a
/// load). wasmtime does not keep that failure, so a few tries with short sleeps get
/// past it; a lasting one is an error. (A guest mapped from the artifact cache needs
/// no memfd: wasmtime uses the mapped file itself as the image.)
pub(crate) fn build_memory_image(module: &Module) -> wasmtime::Result<()> {
    let mut tries = 0;
    loop {
        match module.initialize_copy_on_write_image() {
            Err(_) if tries < 4 => {
                tries += 1;
                std::thread::sleep(Duration::from_millis(4 << tries));
            }
            done => return done,
        }
    }
}

/// A compiled predicate module's key: the sha256 of its IR, and its passes.
pub(crate) type ModuleKey = ([u8; 32], crate::compiled::Passes);

pub(crate) struct Inner {
    pub engine: Engine,
    /// See [`fast_engine_config`]; its epoch advances with `engine`'s.
    pub fast_engine: Engine,
    pub pre: InstancePre<HostState>,
    pub limits: Limits,
    pub origin: ModuleOrigin,
    pub setup_time: Duration,
    pub cache_notes: Vec<String>,
    pub tier: Tier,
    /// Imports of compiled predicate modules (the shared math library), for modules on
    /// `engine` and on `fast_engine`.
    pub compiled_linker: Linker<HostState>,
    pub fast_linker: Linker<HostState>,
    /// Compiled predicate modules by the sha256 of their IR and their passes: a
    /// predicate loaded again (fuzz, sampling, plans) skips Cranelift.
    pub compiled_cache: Mutex<HashMap<ModuleKey, Arc<CompiledPredicate>>>,
    /// Compiled predicates' loads by the sha256 of (tier, object, source): see
    /// `predicate::KeptLoad`.
    pub loads: Mutex<HashMap<[u8; 32], Arc<crate::predicate::KeptLoad>>>,
    /// The artifact cache's directory (the interval guest is cached there too).
    cache_dir: Option<PathBuf>,
    /// The interval guest, compiled at the first compiled load (it lowers) or box query.
    interval: OnceLock<std::result::Result<IntervalModule, String>>,
    _ticker: Ticker,
}

impl Inner {
    /// The interval guest for this engine (compiled, or loaded from the cache, once).
    pub(crate) fn interval_module(&self) -> std::result::Result<&IntervalModule, String> {
        self.interval
            .get_or_init(|| {
                let cache = self
                    .cache_dir
                    .as_deref()
                    .and_then(|d| ArtifactCache::open(d).ok());
                IntervalModule::new(&self.engine, cache.as_ref())
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    /// A store for one fresh instance: memory cap, load fuel, and the deadline armed.
    pub(crate) fn fresh_store(&self) -> wasmtime::Result<wasmtime::Store<HostState>> {
        self.fresh_store_on(&self.engine)
    }

    /// A fresh store for a compiled module, on its engine, with that engine's linker.
    pub(crate) fn compiled_store(
        &self,
        c: &crate::compiled::CompiledPredicate,
    ) -> wasmtime::Result<(wasmtime::Store<HostState>, &Linker<HostState>)> {
        Ok(if c.canonical_nans {
            (self.fresh_store()?, &self.compiled_linker)
        } else {
            (self.fresh_store_on(&self.fast_engine)?, &self.fast_linker)
        })
    }

    fn fresh_store_on(&self, engine: &Engine) -> wasmtime::Result<wasmtime::Store<HostState>> {
        let limits = &self.limits;
        let mut store = wasmtime::Store::new(
            engine,
            HostState::new(limits.memory_bytes, limits.output_bytes),
        );
        store.limiter(|s| &mut s.memory);
        store.set_epoch_deadline(ticks_for(limits.deadline));
        store.set_fuel(limits.fuel_load)?;
        Ok(store)
    }
}

/// A compiled guest ready to run predicates. Cheap to clone; shareable across threads.
#[derive(Clone)]
pub struct Sandbox {
    pub(crate) inner: Arc<Inner>,
}

impl Sandbox {
    /// A sandbox with default limits and the default cache directory.
    pub fn new() -> Result<Sandbox> {
        Sandbox::with_options(SandboxOptions::default())
    }

    /// A sandbox with these limits and cache directory: loads the compiled guest from
    /// the cache if it is there, intact and safe to trust (see [`Sandbox::cache_notes`]
    /// for why not), else pre-initialises and compiles it (seconds) and caches it.
    pub fn with_options(opts: SandboxOptions) -> Result<Sandbox> {
        let started = Instant::now();
        let engine =
            Engine::new(&engine_config(&opts.limits)).context("creating the wasmtime engine")?;

        let key = cache_key(&engine, GUEST_WASM_SHA256, "wizer-v2");
        let mut notes = Vec::new();
        let cache = match opts.cache_dir.as_deref().map(ArtifactCache::open) {
            Some(Ok(c)) => Some(c),
            Some(Err(why)) => {
                notes.push(why);
                None
            }
            None => None,
        };
        let cached = match &cache {
            Some(c) => match c.load(&engine, &key) {
                Lookup::Hit(m) => Some((m, c.artifact_path(&key))),
                Lookup::Miss => None,
                Lookup::Refused(why) => {
                    notes.push(format!("cached artifact not used: {why}"));
                    None
                }
            },
            None => None,
        };
        let (module, origin) = match cached {
            Some((m, path)) => (m, ModuleOrigin::Cached(path)),
            None => {
                let snapshot = crate::prewarm::preinitialize(GUEST_WASM)
                    .context("pre-initialising the Python guest")?;
                let module = Module::new(&engine, &snapshot).context("compiling the guest")?;
                if let Some(c) = &cache {
                    // A read-only or full cache dir only costs speed: carry on without it.
                    let stored = module
                        .serialize()
                        .map_err(anyhow::Error::from)
                        .and_then(|b| c.store(&key, &b));
                    if let Err(e) = stored {
                        notes.push(format!("could not cache the compiled guest: {e:#}"));
                    }
                }
                (module, ModuleOrigin::Compiled)
            }
        };

        build_memory_image(&module).context("building the guest's memory image")?;
        let mut linker = Linker::new(&engine);
        define_imports(&mut linker, &module)?;
        let pre = linker
            .instantiate_pre(&module)
            .context("linking the guest's imports")?;
        let mut compiled_linker = Linker::new(&engine);
        crate::compiled::define_math(&mut compiled_linker)?;
        let fast_engine = Engine::new(&fast_engine_config(&opts.limits))
            .context("creating the wasmtime engine of compiled predicates")?;
        let mut fast_linker = Linker::new(&fast_engine);
        crate::compiled::define_math(&mut fast_linker)?;
        let ticker = Ticker::start(vec![engine.clone(), fast_engine.clone()]);
        Ok(Sandbox {
            inner: Arc::new(Inner {
                engine,
                fast_engine,
                pre,
                limits: opts.limits,
                origin,
                setup_time: started.elapsed(),
                cache_notes: notes,
                tier: opts.tier,
                compiled_linker,
                fast_linker,
                compiled_cache: Mutex::new(HashMap::new()),
                loads: Mutex::new(HashMap::new()),
                cache_dir: opts.cache_dir.clone(),
                interval: OnceLock::new(),
                _ticker: ticker,
            }),
        })
    }

    /// The limits every predicate of this sandbox runs under.
    pub fn limits(&self) -> &Limits {
        &self.inner.limits
    }

    /// Whether the compiled guest came from the cache.
    pub fn origin(&self) -> &ModuleOrigin {
        &self.inner.origin
    }

    /// Why the artifact cache was not used (an unsafe directory, a corrupt or unreadable
    /// artifact, a failed write), one note each; empty when it was used or not asked for.
    pub fn cache_notes(&self) -> &[String] {
        &self.inner.cache_notes
    }

    /// Time spent making this sandbox (cache load, or pre-initialise and compile).
    pub fn setup_time(&self) -> Duration {
        self.inner.setup_time
    }

    /// Makes one fresh instance and drops it, returning how long that took. For
    /// benchmarks: it is the fixed cost every predicate pays before its source loads.
    pub fn time_fresh_instance(&self) -> Result<Duration> {
        crate::predicate::on_guest_stack(&self.inner.limits, || -> Result<Duration> {
            let started = Instant::now();
            let mut store = self.inner.fresh_store()?;
            let instance = self.inner.pre.instantiate(&mut store)?;
            std::hint::black_box(instance);
            Ok(started.elapsed())
        })
        .map_err(anyhow::Error::msg)?
    }

    /// Loads a predicate into a fresh instance. `object` picks
    /// `is_in_constraints_<object>`; `None` takes the only one defined.
    ///
    /// # Contract
    /// `source` is untrusted and may be anything. It is compiled and its module body
    /// run inside the guest, under `Limits::fuel_load`, the memory cap, and the
    /// deadline (cut to `Limits::predicate_time`), on a worker thread whose stack is
    /// larger than the wasm stack limit, so no source can crash or hang the caller
    /// whatever thread it calls from. It is rejected ([`Rejected`], whose audit says
    /// why) if it does not compile, its body raises or hits a limit (even one it
    /// catches), it defines no matching `is_in_constraints_*` function, or a function
    /// name or `object` contains a control character. A bounding box that is not six
    /// finite numbers with min <= max and a finite span is not handed out
    /// ([`LoadInfo::bbox_error`](crate::LoadInfo) says why). Text in the result (names,
    /// messages) comes from the guest: escape it with
    /// [`escape_for_terminal`](crate::escape_for_terminal) before printing.
    ///
    /// ```
    /// let sandbox = stpr_runtime::Sandbox::new()?;
    /// let src = "def is_in_constraints_box(x, y, z):\n    return abs(x) < 1 and abs(y) < 1\n";
    /// let mut p = sandbox.load(src, None)?;
    /// let e = p.evaluate(&[[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]);
    /// assert_eq!(e.verdicts[0], stpr_runtime::Verdict::Forbidden);
    /// assert_eq!(e.verdicts[1], stpr_runtime::Verdict::Allowed);
    /// // A module body that never ends is stopped by fuel and rejected.
    /// let r = sandbox.load("while True:\n    pass\n", None).err().unwrap();
    /// assert_eq!(r.audit.outcome, stpr_runtime::Outcome::OutOfFuel);
    /// # Ok::<(), anyhow::Error>(())
    /// ```
    pub fn load(&self, source: &str, object: Option<&str>) -> Result<Predicate, Rejected> {
        Predicate::load(self.clone(), source, object, self.inner.tier)
    }

    /// Does the one-time work of a sandbox's first predicate now: the first instance of
    /// the guest touches its memory image (built at set-up), the interval
    /// guest's module is loaded at the first compiled load, and the first compile warms
    /// Cranelift. A planning service calls this at start-up so that its first
    /// instruction is answered as fast as the later ones; answers do not change.
    pub fn warm_up(&self) -> Result<()> {
        const WARM: &str =
            "def is_in_constraints_warm_up(x, y, z):\n    return x * x + y * y < 1.0\n";
        let mut p = self
            .load_with_tier(WARM, None, Tier::Compiled)
            .map_err(|r| anyhow::anyhow!("warming the sandbox up: {r}"))?;
        let e = p.classify_boxes(&[[2.0, 3.0, 2.0, 3.0, 0.0, 1.0]]);
        anyhow::ensure!(
            e.verdicts == [crate::BoxVerdict::Allowed],
            "warming the sandbox up: a box query answered {:?} ({})",
            e.verdicts,
            e.message.unwrap_or_default()
        );
        Ok(())
    }

    /// [`Sandbox::load`] on the given tier instead of the sandbox's default.
    pub fn load_with_tier(
        &self,
        source: &str,
        object: Option<&str>,
        tier: Tier,
    ) -> Result<Predicate, Rejected> {
        Predicate::load(self.clone(), source, object, tier)
    }

    /// [`Sandbox::load`] on the compiled tier with `ir` in place of the lowering's
    /// translation of `source`: for testing what a load checks of a translation (the
    /// bounding box, the translation check) with a wrong one. Such a load is not kept.
    #[doc(hidden)]
    pub fn load_with_translation(
        &self,
        source: &str,
        object: Option<&str>,
        ir: &[u8],
    ) -> Result<Predicate, Rejected> {
        Predicate::load_translated(self.clone(), source, object, Tier::Auto, Some(ir))
    }

    /// The tier [`Sandbox::load`] asks for.
    pub fn tier(&self) -> Tier {
        self.inner.tier
    }
}

/// Advances the engines' epochs every [`EPOCH_TICK`]; stops when the sandbox goes away.
struct Ticker {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Ticker {
    fn start(engines: Vec<Engine>) -> Ticker {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("stpr-epoch".into())
            .spawn(move || {
                while !flag.load(Ordering::Relaxed) {
                    std::thread::sleep(EPOCH_TICK);
                    engines.iter().for_each(Engine::increment_epoch);
                }
            })
            .ok();
        Ticker { stop, thread }
    }
}

impl Drop for Ticker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verdict::{abi, Verdict};

    fn test_sandbox() -> Sandbox {
        let dir =
            std::env::temp_dir().join(format!("stpr-unit-cache-{}", unsafe { libc::geteuid() }));
        Sandbox::with_options(SandboxOptions {
            limits: Limits::default(),
            cache_dir: Some(dir),
            tier: crate::Tier::Auto,
        })
        .expect("sandbox")
    }

    #[test]
    fn the_guests_digests_from_the_build_are_theirs() {
        use sha2::Digest;
        assert_eq!(
            GUEST_WASM_SHA256,
            hex::encode(sha2::Sha256::digest(GUEST_WASM))
        );
        assert_eq!(
            crate::interval::INTERVAL_WASM_SHA256,
            hex::encode(sha2::Sha256::digest(crate::INTERVAL_WASM))
        );
    }

    #[test]
    fn a_warmed_up_sandbox_has_its_interval_module_and_answers_as_before() {
        let sb = test_sandbox();
        assert!(sb.inner.interval.get().is_none());
        sb.warm_up().unwrap();
        assert!(matches!(sb.inner.interval.get(), Some(Ok(_))));
        let src = "def is_in_constraints_disk(x, y, z):\n    return x * x + y * y < 4.0\n";
        let mut p = sb.load_with_tier(src, None, crate::Tier::Compiled).unwrap();
        let e = p.classify_boxes(&[
            [0.0, 0.5, 0.0, 0.5, 0.0, 1.0],
            [3.0, 4.0, 0.0, 1.0, 0.0, 1.0],
        ]);
        assert_eq!(
            e.verdicts,
            [crate::BoxVerdict::Forbidden, crate::BoxVerdict::Allowed]
        );
        let v = p.evaluate(&[[1.0, 1.0, 0.0], [2.0, 0.0, 0.0]]).verdicts;
        assert_eq!(v, [Verdict::Forbidden, Verdict::Allowed]);
    }

    #[test]
    fn the_guest_and_the_host_agree_on_the_abi() {
        let sb = test_sandbox();
        let inner = &sb.inner;
        let mut store = inner.fresh_store().unwrap();
        let instance = inner.pre.instantiate(&mut store).unwrap();
        instance
            .get_typed_func::<(), ()>(&mut store, "stpr_abi")
            .unwrap()
            .call(&mut store, ())
            .unwrap();
        let ptr = instance
            .get_typed_func::<(), u32>(&mut store, "stpr_msg_ptr")
            .unwrap()
            .call(&mut store, ())
            .unwrap();
        let len = instance
            .get_typed_func::<(), u32>(&mut store, "stpr_msg_len")
            .unwrap()
            .call(&mut store, ())
            .unwrap();
        let memory = instance.get_memory(&mut store, "memory").unwrap();
        let text =
            String::from_utf8_lossy(&memory.data(&store)[ptr as usize..(ptr + len) as usize])
                .into_owned();
        let codes: Vec<String> = abi::ALL_CODES.iter().map(|c| c.to_string()).collect();
        let host = format!(
            "codes {}\nimports {}\nmax_message {}",
            codes.join(","),
            crate::ALLOWED_IMPORTS.join(","),
            abi::MAX_MESSAGE
        );
        assert_eq!(text, host, "the built guest's ABI differs from the host's");
        // Every code the guest can send maps to a distinct meaning on the host.
        let verdicts: std::collections::HashSet<_> = abi::ALL_CODES
            .iter()
            .map(|c| Verdict::from_guest(*c))
            .collect();
        assert!(verdicts.len() >= abi::ALL_CODES.len() - 1);
        assert_eq!(Verdict::from_guest(abi::CODE_ALLOWED), Verdict::Allowed);
        assert_eq!(
            Verdict::from_guest(200),
            Verdict::Error(crate::PointError::Trap)
        );
    }

    #[test]
    fn the_engine_canonicalises_nans() {
        let on = "\"enable_nan_canonicalization\": (\"true\"";
        let text = format!("{:?}", engine_config(&Limits::default()));
        assert!(text.contains(on), "{text}");
        let fast = format!("{:?}", fast_engine_config(&Limits::default()));
        assert!(!fast.contains(on), "{fast}");
    }
}
