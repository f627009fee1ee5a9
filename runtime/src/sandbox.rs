//! The sandbox: one wasmtime engine and the compiled guest, from which every predicate
//! gets a fresh instance of its own.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::Result;
use wasmtime::error::Context as _;
use wasmtime::{Config, Engine, InstancePre, Linker, Module, OptLevel};

use crate::cache::{cache_key, default_cache_dir, ArtifactCache};
use crate::host::{define_imports, HostState};
use crate::limits::Limits;
use crate::predicate::{Predicate, Rejected};

/// The guest module, built by build.rs from ../guest-sdk.
pub static GUEST_WASM: &[u8] = include_bytes!(env!("STPR_GUEST_WASM_PATH"));

/// How often the deadline clock ticks.
pub(crate) const EPOCH_TICK: Duration = Duration::from_millis(1);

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
    pub limits: Limits,
    /// Artifact cache directory; `None` compiles every time.
    pub cache_dir: Option<PathBuf>,
}

impl Default for SandboxOptions {
    fn default() -> Self {
        SandboxOptions {
            limits: Limits::default(),
            cache_dir: default_cache_dir(),
        }
    }
}

pub(crate) struct Inner {
    pub engine: Engine,
    pub pre: InstancePre<HostState>,
    pub limits: Limits,
    pub origin: ModuleOrigin,
    pub setup_time: Duration,
    _ticker: Ticker,
}

impl Inner {
    /// A store for one fresh instance: memory cap, load fuel, and the deadline armed.
    pub(crate) fn fresh_store(&self) -> wasmtime::Result<wasmtime::Store<HostState>> {
        let limits = &self.limits;
        let mut store = wasmtime::Store::new(
            &self.engine,
            HostState::new(limits.memory_bytes, limits.output_bytes),
        );
        store.limiter(|s| &mut s.memory);
        store.set_epoch_deadline(
            (limits.deadline.as_micros() / EPOCH_TICK.as_micros()).max(1) as u64,
        );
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

    pub fn with_options(opts: SandboxOptions) -> Result<Sandbox> {
        let started = Instant::now();
        let mut config = Config::new();
        config
            .consume_fuel(true)
            .epoch_interruption(true)
            .max_wasm_stack(opts.limits.max_wasm_stack)
            .cranelift_opt_level(OptLevel::Speed)
            .parallel_compilation(true);
        let engine = Engine::new(&config).context("creating the wasmtime engine")?;

        let key = cache_key(&engine, GUEST_WASM, "wizer-v1");
        let cache = opts.cache_dir.as_deref().map(ArtifactCache::new);
        let cached = cache.as_ref().and_then(|c| c.load(&engine, &key));
        let (module, origin) = match cached {
            Some(m) => (
                m,
                ModuleOrigin::Cached(cache.as_ref().unwrap().artifact_path(&key)),
            ),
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
                        eprintln!("stpr: warning: could not cache the compiled guest: {e:#}");
                    }
                }
                (module, ModuleOrigin::Compiled)
            }
        };

        let mut linker = Linker::new(&engine);
        define_imports(&mut linker, &module)?;
        let pre = linker
            .instantiate_pre(&module)
            .context("linking the guest's imports")?;
        let ticker = Ticker::start(engine.clone());
        Ok(Sandbox {
            inner: Arc::new(Inner {
                engine,
                pre,
                limits: opts.limits,
                origin,
                setup_time: started.elapsed(),
                _ticker: ticker,
            }),
        })
    }

    pub fn limits(&self) -> &Limits {
        &self.inner.limits
    }

    pub fn origin(&self) -> &ModuleOrigin {
        &self.inner.origin
    }

    /// Time spent making this sandbox (cache load, or pre-initialise and compile).
    pub fn setup_time(&self) -> Duration {
        self.inner.setup_time
    }

    /// Makes one fresh instance and drops it, returning how long that took. For
    /// benchmarks: it is the fixed cost every predicate pays before its source loads.
    pub fn time_fresh_instance(&self) -> Result<Duration> {
        let started = Instant::now();
        let mut store = self.inner.fresh_store()?;
        let instance = self.inner.pre.instantiate(&mut store)?;
        std::hint::black_box(instance);
        Ok(started.elapsed())
    }

    /// Loads a predicate into a fresh instance. `object` picks
    /// `is_in_constraints_<object>`; `None` takes the only one defined.
    ///
    /// ```no_run
    /// let sandbox = stpr_runtime::Sandbox::new()?;
    /// let src = "def is_in_constraints_box(x, y, z):\n    return abs(x) < 1 and abs(y) < 1\n";
    /// let mut p = sandbox.load(src, None)?;
    /// let e = p.evaluate(&[[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]);
    /// assert_eq!(e.verdicts[0], stpr_runtime::Verdict::Forbidden);
    /// # Ok::<(), anyhow::Error>(())
    /// ```
    pub fn load(&self, source: &str, object: Option<&str>) -> Result<Predicate, Rejected> {
        Predicate::load(self.clone(), source, object)
    }
}

/// Advances the engine's epoch every [`EPOCH_TICK`]; stops when the sandbox goes away.
struct Ticker {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Ticker {
    fn start(engine: Engine) -> Ticker {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("stpr-epoch".into())
            .spawn(move || {
                while !flag.load(Ordering::Relaxed) {
                    std::thread::sleep(EPOCH_TICK);
                    engine.increment_epoch();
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
