//! Everything the guest can call on the host: the `stpr.point` meter and a WASI
//! preview 1 made of stubs.
//!
//! No real WASI implementation is linked. Each import the guest has is defined here, and
//! none of them reaches a file, a socket, the environment, the real clock or the real
//! entropy source: the clock is fixed, "random" bytes come from a fixed-seed generator,
//! sleeps return at once (so a deadline cannot be defeated by blocking in the host),
//! and output goes to a capped buffer. Imports not known here get a stub that returns
//! `ENOSYS`, so a guest rebuilt with new imports still cannot reach the host.

use wasmtime::{
    Caller, Error, Extern, Linker, Memory, Module, ResourceLimiter, Result, Val, ValType,
};

/// 2026-01-01T00:00:00Z: the only time a predicate ever sees.
pub(crate) const FIXED_TIME_NS: u64 = 1_767_225_600 * 1_000_000_000;

const ERRNO_SUCCESS: i32 = 0;
const ERRNO_BADF: i32 = 8;
const ERRNO_NOSYS: i32 = 52;
const ERRNO_NOTCAPABLE: i32 = 76;
const ERRNO_SPIPE: i32 = 70;

/// Per-store state: limits, the fuel meter and the captured output.
pub(crate) struct HostState {
    pub memory: MemoryLimiter,
    pub meter: PointMeter,
    pub output: Vec<u8>,
    pub output_cap: usize,
    pub output_dropped: u64,
    rng: u64,
}

impl HostState {
    pub fn new(memory_bytes: u64, output_cap: usize) -> HostState {
        HostState {
            memory: MemoryLimiter {
                limit: memory_bytes as usize,
                peak: 0,
                denied: false,
            },
            meter: PointMeter::default(),
            output: Vec::new(),
            output_cap,
            output_dropped: 0,
            rng: 0x5DEE_CE66_D1CE_F00D,
        }
    }

    fn next_random(&mut self) -> u8 {
        // xorshift64*: deterministic, so every instance sees the same bytes.
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
    }
}

/// Caps linear memory and remembers its high-water mark and any refusal.
pub(crate) struct MemoryLimiter {
    pub limit: usize,
    pub peak: usize,
    pub denied: bool,
}

impl ResourceLimiter for MemoryLimiter {
    fn memory_growing(
        &mut self,
        _current: usize,
        desired: usize,
        _max: Option<usize>,
    ) -> Result<bool> {
        if desired > self.limit {
            self.denied = true;
            return Ok(false);
        }
        self.peak = self.peak.max(desired);
        Ok(true)
    }

    fn table_growing(
        &mut self,
        _current: usize,
        desired: usize,
        _max: Option<usize>,
    ) -> Result<bool> {
        Ok(desired <= 1 << 20)
    }
}

/// Meters fuel point by point. The guest calls `stpr.point(i)` before point `i` and
/// `stpr.point(n)` after the last; between two calls the store holds exactly the fuel
/// that point may use, so a runaway point traps with `OutOfFuel` on its own budget.
#[derive(Default)]
pub(crate) struct PointMeter {
    /// Fuel put in the store at the last hook.
    pub budget: u64,
    /// What is left of the batch's fuel.
    pub batch_left: u64,
    pub per_point: u64,
    /// The point being evaluated, if any.
    pub current: Option<u32>,
    /// Fuel used by each finished point of this call, in order.
    pub used: Vec<u64>,
    /// Set when the batch's budget, not the point's, ran out.
    pub batch_exhausted: bool,
    /// Points during which the memory limit refused a growth (Python then usually sees
    /// a MemoryError, which alone would not say that a limit was hit).
    pub memory_denied: Vec<u32>,
}

impl PointMeter {
    pub fn start(&mut self, per_point: u64, batch_left: u64) -> u64 {
        self.per_point = per_point;
        self.batch_left = batch_left;
        self.current = None;
        self.used.clear();
        self.batch_exhausted = false;
        self.memory_denied.clear();
        self.budget = per_point.min(batch_left);
        self.budget
    }
}

#[derive(Debug)]
pub(crate) struct BatchFuelExhausted;

impl std::fmt::Display for BatchFuelExhausted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the batch's fuel budget is used up")
    }
}
impl std::error::Error for BatchFuelExhausted {}

#[derive(Debug)]
pub(crate) struct GuestExit(pub i32);

impl std::fmt::Display for GuestExit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the guest called proc_exit({})", self.0)
    }
}
impl std::error::Error for GuestExit {}

fn point_hook(mut caller: Caller<'_, HostState>, i: u32) -> Result<()> {
    let remaining = caller.get_fuel()?;
    let state = caller.data_mut();
    if std::mem::take(&mut state.memory.denied) {
        if let Some(prev) = state.meter.current {
            state.meter.memory_denied.push(prev);
        }
    }
    let meter = &mut state.meter;
    let used = meter.budget.saturating_sub(remaining);
    meter.batch_left = meter.batch_left.saturating_sub(used);
    if meter.current.is_some() {
        meter.used.push(used);
    }
    meter.current = Some(i);
    meter.budget = meter.per_point.min(meter.batch_left);
    if meter.budget == 0 {
        meter.batch_exhausted = true;
        return Err(BatchFuelExhausted.into());
    }
    let budget = meter.budget;
    caller.set_fuel(budget)?;
    Ok(())
}

fn memory(caller: &mut Caller<'_, HostState>) -> Result<Memory> {
    match caller.get_export("memory") {
        Some(Extern::Memory(m)) => Ok(m),
        _ => Err(Error::msg("the guest exports no memory")),
    }
}

fn write_bytes(caller: &mut Caller<'_, HostState>, ptr: u32, bytes: &[u8]) -> Result<()> {
    let mem = memory(caller)?;
    mem.write(caller, ptr as usize, bytes)
        .map_err(|_| Error::msg("the guest passed a pointer outside its memory"))
}

fn write_u32(caller: &mut Caller<'_, HostState>, ptr: u32, v: u32) -> Result<()> {
    write_bytes(caller, ptr, &v.to_le_bytes())
}

fn read_u32(caller: &mut Caller<'_, HostState>, ptr: u32) -> Result<u32> {
    let mem = memory(caller)?;
    let mut b = [0u8; 4];
    mem.read(caller, ptr as usize, &mut b)
        .map_err(|_| Error::msg("the guest passed a pointer outside its memory"))?;
    Ok(u32::from_le_bytes(b))
}

const WASI: &str = "wasi_snapshot_preview1";

/// The WASI functions given a specific stub below.
const STUBBED: &[&str] = &[
    "random_get",
    "args_sizes_get",
    "environ_sizes_get",
    "args_get",
    "environ_get",
    "clock_res_get",
    "clock_time_get",
    "fd_write",
    "fd_read",
    "fd_fdstat_get",
    "fd_seek",
    "fd_close",
    "fd_prestat_get",
    "fd_prestat_dir_name",
    "fd_filestat_get",
    "fd_readdir",
    "path_filestat_get",
    "path_open",
    "poll_oneoff",
    "proc_exit",
    "sched_yield",
];

/// Defines `stpr.point` and every WASI import of `module` on `linker`.
pub(crate) fn define_imports(linker: &mut Linker<HostState>, module: &Module) -> Result<()> {
    linker.func_wrap("stpr", "point", point_hook)?;

    linker.func_wrap(
        WASI,
        "random_get",
        |mut c: Caller<'_, HostState>, buf: u32, len: u32| -> Result<i32> {
            let bytes: Vec<u8> = (0..len).map(|_| c.data_mut().next_random()).collect();
            write_bytes(&mut c, buf, &bytes)?;
            Ok(ERRNO_SUCCESS)
        },
    )?;
    for name in ["args_sizes_get", "environ_sizes_get"] {
        linker.func_wrap(
            WASI,
            name,
            |mut c: Caller<'_, HostState>, count: u32, size: u32| -> Result<i32> {
                write_u32(&mut c, count, 0)?;
                write_u32(&mut c, size, 0)?;
                Ok(ERRNO_SUCCESS)
            },
        )?;
    }
    for name in ["args_get", "environ_get"] {
        linker.func_wrap(
            WASI,
            name,
            |_: Caller<'_, HostState>, _: u32, _: u32| -> i32 { ERRNO_SUCCESS },
        )?;
    }
    linker.func_wrap(
        WASI,
        "clock_res_get",
        |mut c: Caller<'_, HostState>, _id: u32, out: u32| -> Result<i32> {
            write_bytes(&mut c, out, &1_000_000u64.to_le_bytes())?;
            Ok(ERRNO_SUCCESS)
        },
    )?;
    linker.func_wrap(
        WASI,
        "clock_time_get",
        |mut c: Caller<'_, HostState>, _id: u32, _precision: u64, out: u32| -> Result<i32> {
            write_bytes(&mut c, out, &FIXED_TIME_NS.to_le_bytes())?;
            Ok(ERRNO_SUCCESS)
        },
    )?;
    linker.func_wrap(
        WASI,
        "fd_write",
        |mut c: Caller<'_, HostState>,
         fd: u32,
         iovs: u32,
         iovs_len: u32,
         nwritten: u32|
         -> Result<i32> {
            if fd != 1 && fd != 2 {
                return Ok(ERRNO_BADF);
            }
            let mem = memory(&mut c)?;
            let mut total: u64 = 0;
            for k in 0..iovs_len.min(1024) {
                let base = read_u32(&mut c, iovs + 8 * k)?;
                let len = read_u32(&mut c, iovs + 8 * k + 4)?;
                total += len as u64;
                let (data, state) = mem.data_and_store_mut(&mut c);
                let end = (base as usize).checked_add(len as usize);
                let Some(slice) = end.and_then(|e| data.get(base as usize..e)) else {
                    return Err(Error::msg("the guest passed a buffer outside its memory"));
                };
                let room = state.output_cap.saturating_sub(state.output.len());
                let keep = room.min(slice.len());
                state.output.extend_from_slice(&slice[..keep]);
                state.output_dropped += (slice.len() - keep) as u64;
            }
            // Report everything as written: a predicate that floods output is not
            // stopped, it just stops being heard.
            write_u32(&mut c, nwritten, total.min(u32::MAX as u64) as u32)?;
            Ok(ERRNO_SUCCESS)
        },
    )?;
    linker.func_wrap(
        WASI,
        "fd_read",
        |mut c: Caller<'_, HostState>, fd: u32, _iovs: u32, _len: u32, nread: u32| -> Result<i32> {
            if fd != 0 {
                return Ok(ERRNO_BADF);
            }
            write_u32(&mut c, nread, 0)?; // stdin is always at end of file
            Ok(ERRNO_SUCCESS)
        },
    )?;
    linker.func_wrap(
        WASI,
        "fd_fdstat_get",
        |mut c: Caller<'_, HostState>, fd: u32, out: u32| -> Result<i32> {
            if fd > 2 {
                return Ok(ERRNO_BADF);
            }
            // filetype character device, no flags, rights to read (stdin) or write.
            let mut stat = [0u8; 24];
            stat[0] = 2;
            let rights: u64 = if fd == 0 { 1 << 1 } else { 1 << 6 };
            stat[8..16].copy_from_slice(&rights.to_le_bytes());
            write_bytes(&mut c, out, &stat)?;
            Ok(ERRNO_SUCCESS)
        },
    )?;
    linker.func_wrap(
        WASI,
        "fd_seek",
        |fd: u32, _off: i64, _whence: u32, _out: u32| -> i32 {
            if fd <= 2 {
                ERRNO_SPIPE
            } else {
                ERRNO_BADF
            }
        },
    )?;
    // No preopened directories: fd_prestat_get's EBADF ends the guest's search for them.
    linker.func_wrap(WASI, "fd_close", |_fd: u32| -> i32 { ERRNO_BADF })?;
    linker.func_wrap(WASI, "fd_prestat_get", |_fd: u32, _out: u32| -> i32 {
        ERRNO_BADF
    })?;
    linker.func_wrap(
        WASI,
        "fd_prestat_dir_name",
        |_fd: u32, _p: u32, _l: u32| -> i32 { ERRNO_BADF },
    )?;
    linker.func_wrap(WASI, "fd_filestat_get", |_fd: u32, _out: u32| -> i32 {
        ERRNO_BADF
    })?;
    linker.func_wrap(
        WASI,
        "fd_readdir",
        |_fd: u32, _b: u32, _l: u32, _c: u64, _o: u32| -> i32 { ERRNO_BADF },
    )?;
    linker.func_wrap(
        WASI,
        "path_filestat_get",
        |_fd: u32, _f: u32, _p: u32, _l: u32, _o: u32| -> i32 { ERRNO_NOTCAPABLE },
    )?;
    linker.func_wrap(
        WASI,
        "path_open",
        |_fd: u32,
         _df: u32,
         _p: u32,
         _l: u32,
         _o: u32,
         _rb: u64,
         _ri: u64,
         _ff: u32,
         _out: u32|
         -> i32 { ERRNO_NOTCAPABLE },
    )?;
    linker.func_wrap(
        WASI,
        "poll_oneoff",
        |mut c: Caller<'_, HostState>,
         subs: u32,
         events: u32,
         n: u32,
         nevents: u32|
         -> Result<i32> {
            // Every clock subscription fires at once; fd subscriptions fail with EBADF.
            // A sleeping predicate therefore only burns fuel, never host time.
            let n = n.min(64);
            let mem = memory(&mut c)?;
            for k in 0..n {
                let mut sub = [0u8; 48];
                mem.read(&c, (subs + 48 * k) as usize, &mut sub)
                    .map_err(|_| Error::msg("the guest passed a pointer outside its memory"))?;
                let tag = sub[8];
                let mut ev = [0u8; 32];
                ev[0..8].copy_from_slice(&sub[0..8]);
                if tag != 0 {
                    ev[8..10].copy_from_slice(&(ERRNO_BADF as u16).to_le_bytes());
                }
                ev[10] = tag;
                write_bytes(&mut c, events + 32 * k, &ev)?;
            }
            write_u32(&mut c, nevents, n)?;
            Ok(ERRNO_SUCCESS)
        },
    )?;
    linker.func_wrap(WASI, "proc_exit", |code: i32| -> Result<()> {
        Err(GuestExit(code).into())
    })?;
    linker.func_wrap(WASI, "sched_yield", || -> i32 { ERRNO_SUCCESS })?;

    // Anything else the guest imports from WASI answers ENOSYS.
    for import in module.imports() {
        if import.module() != WASI {
            continue;
        }
        if STUBBED.contains(&import.name()) {
            continue;
        }
        let Some(ty) = import.ty().func().cloned() else {
            return Err(Error::msg(format!(
                "the guest imports a non-function {}::{}",
                import.module(),
                import.name()
            )));
        };
        let results: Vec<ValType> = ty.results().collect();
        linker.func_new(WASI, import.name(), ty, move |_c, _args, out| {
            for (slot, t) in out.iter_mut().zip(&results) {
                *slot = match t {
                    ValType::I32 => Val::I32(ERRNO_NOSYS),
                    ValType::I64 => Val::I64(ERRNO_NOSYS as i64),
                    _ => Val::I32(0),
                };
            }
            Ok(())
        })?;
    }
    Ok(())
}
