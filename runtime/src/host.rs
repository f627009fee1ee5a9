//! Everything the guests (Python and interval) can call on the host: the `stpr.point`
//! meter and a WASI preview 1 made of stubs.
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
                limit: usize::try_from(memory_bytes).unwrap_or(usize::MAX),
                memory: 0,
                tables: 0,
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

/// Bytes wasmtime spends per table element (a pointer each, per its docs).
const TABLE_ELEMENT_BYTES: usize = std::mem::size_of::<usize>();

/// Caps linear memory plus tables together (both are host memory a guest can make
/// the host allocate) and remembers the high-water mark and any refusal.
pub(crate) struct MemoryLimiter {
    pub limit: usize,
    /// Current linear memory, in bytes.
    pub memory: usize,
    /// Current table storage, in bytes.
    pub tables: usize,
    pub peak: usize,
    pub denied: bool,
}

impl MemoryLimiter {
    fn admit(&mut self, memory: usize, tables: usize) -> bool {
        match memory.checked_add(tables) {
            Some(total) if total <= self.limit => {
                self.memory = memory;
                self.tables = tables;
                self.peak = self.peak.max(total);
                true
            }
            _ => {
                self.denied = true;
                false
            }
        }
    }
}

impl ResourceLimiter for MemoryLimiter {
    fn memory_growing(
        &mut self,
        _current: usize,
        desired: usize,
        _max: Option<usize>,
    ) -> Result<bool> {
        Ok(self.admit(desired, self.tables))
    }

    fn table_growing(
        &mut self,
        current: usize,
        desired: usize,
        _max: Option<usize>,
    ) -> Result<bool> {
        // Only growth is charged: the guest has one table, so `current` is ours.
        let grow = desired
            .saturating_sub(current)
            .saturating_mul(TABLE_ELEMENT_BYTES);
        Ok(self.admit(self.memory, self.tables.saturating_add(grow)))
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
    /// Points in the current chunk: the guest may report `0..=points`, in order.
    pub points: u32,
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
    pub fn start(&mut self, per_point: u64, batch_left: u64, points: u32) -> u64 {
        self.per_point = per_point;
        self.points = points;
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

/// The guest broke the host protocol (a pointer, size or index the host refuses).
#[derive(Debug)]
pub(crate) struct GuestProtocol(pub String);

impl std::fmt::Display for GuestProtocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the guest broke the host protocol: {}", self.0)
    }
}
impl std::error::Error for GuestProtocol {}

fn protocol(msg: impl Into<String>) -> Error {
    GuestProtocol(msg.into()).into()
}

fn point_hook(mut caller: Caller<'_, HostState>, i: u32) -> Result<()> {
    let remaining = caller.get_fuel()?;
    let state = caller.data_mut();
    // Indices go into the host's per-point vectors: only the next one is accepted.
    let expected = state.meter.current.map_or(Some(0), |c| c.checked_add(1));
    if expected != Some(i) || i > state.meter.points {
        return Err(protocol(format!(
            "reported point {i}, expected {} of {}",
            expected.map_or("none".to_owned(), |e| e.to_string()),
            state.meter.points
        )));
    }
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

/// `ptr..ptr + len` if it lies inside a memory of `size` bytes: checked arithmetic, so
/// a guest cannot wrap around the address space.
pub(crate) fn guest_range(ptr: u32, len: u64, size: usize) -> Result<std::ops::Range<usize>> {
    let start = ptr as u64;
    match start.checked_add(len) {
        Some(end) if end <= size as u64 => Ok(start as usize..end as usize),
        _ => Err(protocol(format!(
            "a buffer of {len} bytes at {ptr:#x} is outside its {size}-byte memory"
        ))),
    }
}

/// `base + k * stride` for the k-th record of a guest array, without wrapping.
fn element(base: u32, k: u32, stride: u32) -> Result<u32> {
    k.checked_mul(stride)
        .and_then(|o| base.checked_add(o))
        .ok_or_else(|| protocol(format!("record {k} of an array at {base:#x} wraps around")))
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
            // Bounds first, then fill in place: a guest-chosen length never sizes a
            // host allocation.
            let mem = memory(&mut c)?;
            let (data, state) = mem.data_and_store_mut(&mut c);
            let range = guest_range(buf, len as u64, data.len())?;
            for b in &mut data[range] {
                *b = state.next_random();
            }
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
                let iov = element(iovs, k, 8)?;
                let base = read_u32(&mut c, iov)?;
                let len = read_u32(&mut c, element(iov, 1, 4)?)?;
                total += len as u64;
                let (data, state) = mem.data_and_store_mut(&mut c);
                let slice = &data[guest_range(base, len as u64, data.len())?];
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
                mem.read(&c, element(subs, k, 48)? as usize, &mut sub)
                    .map_err(|_| Error::msg("the guest passed a pointer outside its memory"))?;
                let tag = sub[8];
                let mut ev = [0u8; 32];
                ev[0..8].copy_from_slice(&sub[0..8]);
                if tag != 0 {
                    ev[8..10].copy_from_slice(&(ERRNO_BADF as u16).to_le_bytes());
                }
                ev[10] = tag;
                write_bytes(&mut c, element(events, k, 32)?, &ev)?;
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use wasm_encoder::{
        CodeSection, EntityType, ExportKind, ExportSection, Function, FunctionSection,
        ImportSection, Instruction, MemorySection, MemoryType, TypeSection, ValType as WValType,
    };
    use wasmtime::{Engine, Store};

    /// A module with one page of memory, the imports `stpr.point(i32)` and
    /// `random_get(i32, i32) -> i32`, and exported functions `name() -> i32` with
    /// the given bodies (each ends with an i32 on the stack); a name starting with
    /// `void:` is exported without the prefix as `() -> ()`.
    pub(crate) fn module(funcs: &[(&str, Vec<Instruction<'static>>)]) -> Vec<u8> {
        let mut types = TypeSection::new();
        types.ty().function([WValType::I32], []);
        types
            .ty()
            .function([WValType::I32, WValType::I32], [WValType::I32]);
        types.ty().function([], [WValType::I32]);
        types.ty().function([], []);
        let mut imports = ImportSection::new();
        imports.import("stpr", "point", EntityType::Function(0));
        imports.import(WASI, "random_get", EntityType::Function(1));
        let mut fs = FunctionSection::new();
        let mut exports = ExportSection::new();
        let mut code = CodeSection::new();
        for (k, (name, body)) in funcs.iter().enumerate() {
            let (name, ty) = match name.strip_prefix("void:") {
                Some(n) => (n, 3),
                None => (*name, 2),
            };
            fs.function(ty);
            exports.export(name, ExportKind::Func, 2 + k as u32);
            let mut f = Function::new([]);
            for ins in body {
                f.instruction(ins);
            }
            f.instruction(&Instruction::End);
            code.function(&f);
        }
        let mut mem = MemorySection::new();
        mem.memory(MemoryType {
            minimum: 1,
            maximum: None,
            memory64: false,
            shared: false,
            page_size_log2: None,
        });
        exports.export("memory", ExportKind::Memory, 0);
        let mut m = wasm_encoder::Module::new();
        m.section(&types)
            .section(&imports)
            .section(&fs)
            .section(&mem)
            .section(&exports)
            .section(&code);
        m.finish()
    }

    fn call(wasm: &[u8], name: &str, points: u32) -> Result<i32> {
        let mut config = wasmtime::Config::new();
        config.consume_fuel(true);
        let engine = Engine::new(&config)?;
        let module = Module::new(&engine, wasm)?;
        let mut linker = Linker::new(&engine);
        define_imports(&mut linker, &module)?;
        let mut store = Store::new(&engine, HostState::new(1 << 20, 1024));
        let budget = store.data_mut().meter.start(1 << 40, 1 << 50, points);
        store.set_fuel(budget)?;
        let instance = linker.instantiate(&mut store, &module)?;
        instance
            .get_typed_func::<(), i32>(&mut store, name)?
            .call(&mut store, ())
    }

    #[test]
    fn random_get_checks_bounds_before_allocating() {
        // Before: a Vec of `len` bytes was built first (here 4 GiB - 16).
        let wasm = module(&[(
            "f",
            vec![
                Instruction::I32Const(16),
                Instruction::I32Const(-16),
                Instruction::Call(1),
            ],
        )]);
        let started = std::time::Instant::now();
        let err = call(&wasm, "f", 0).unwrap_err();
        assert!(
            format!("{err:#}").contains("outside its 65536-byte memory"),
            "{err:#}"
        );
        assert!(started.elapsed() < std::time::Duration::from_secs(1));
        let ok = module(&[(
            "f",
            vec![
                Instruction::I32Const(0),
                Instruction::I32Const(64),
                Instruction::Call(1),
            ],
        )]);
        assert_eq!(call(&ok, "f", 0).unwrap(), ERRNO_SUCCESS);
    }

    #[test]
    fn point_indices_must_come_in_order_and_in_range() {
        let calls = |ids: &[i32]| {
            let mut body = Vec::new();
            for &i in ids {
                body.push(Instruction::I32Const(i));
                body.push(Instruction::Call(0));
            }
            body.push(Instruction::I32Const(0));
            module(&[("f", body)])
        };
        assert!(call(&calls(&[0, 1, 2]), "f", 2).is_ok());
        // Before: the host stored such indices and later indexed its vectors with them.
        for bad in [&[0, 1_000_000][..], &[0, 2], &[1], &[0, 1, 2, 3]] {
            let err = call(&calls(bad), "f", 2).unwrap_err();
            assert!(
                format!("{err:#}").contains("broke the host protocol"),
                "{bad:?}: {err:#}"
            );
        }
    }

    #[test]
    fn guest_ranges_never_wrap() {
        assert_eq!(guest_range(10, 6, 16).unwrap(), 10..16);
        assert!(guest_range(10, 7, 16).is_err());
        assert!(guest_range(u32::MAX, 2, usize::MAX).is_ok_and(|r| r.end == u32::MAX as usize + 2));
        assert!(element(u32::MAX - 8, 2, 8).is_err());
        assert_eq!(element(16, 2, 8).unwrap(), 32);
    }

    #[test]
    fn tables_count_against_the_memory_cap() {
        let mut l = HostState::new(96 << 20, 0).memory;
        assert!(l.memory_growing(0, 95 << 20, None).unwrap());
        // 500,000 more elements are ~4 MB: with 95 MiB of memory that is over 96 MiB.
        assert!(
            !l.table_growing(0, 500_000, None).unwrap(),
            "table growth past the cap allowed"
        );
        assert!(l.denied);
        assert!(l.table_growing(0, 1000, None).unwrap());
        // And memory growth sees the table's share.
        assert!(!l.memory_growing(95 << 20, 96 << 20, None).unwrap());
    }
}
