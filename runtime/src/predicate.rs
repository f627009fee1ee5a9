//! A loaded predicate: its own instance, batch evaluation that survives traps, and the
//! running audit.

use std::time::Instant;

use sha2::{Digest, Sha256};
use wasmtime::Result;
use wasmtime::{Memory, Store, Trap, TypedFunc};

use crate::audit::{Audit, FuelStats, Outcome};
use crate::host::{BatchFuelExhausted, GuestExit, HostState};
use crate::sandbox::{Sandbox, EPOCH_TICK};
use crate::verdict::{PointError, Verdict};

/// Points handed to the guest per call: bounds the guest-side buffers.
const CHUNK: usize = 4096;

/// A predicate that did not load: why, and its audit (boxed: an `Err` stays small).
#[derive(Debug, Clone)]
pub struct Rejected {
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
}

/// What the guest found when the source was loaded.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadInfo {
    /// `is_in_constraints_<obj>`.
    pub function: String,
    /// `get_bounding_box_<obj>` if defined.
    pub bbox_function: Option<String>,
    /// Its value, if defined and valid.
    pub bbox: Option<[f64; 6]>,
    /// Why the bounding-box function's value was refused, if it was.
    pub bbox_error: Option<String>,
}

/// An untrusted predicate in its own sandboxed instance.
pub struct Predicate {
    sandbox: Sandbox,
    source: String,
    object: Option<String>,
    info: LoadInfo,
    live: Option<Live>,
    audit: Audit,
    fuel_samples: Vec<u64>,
}

impl Predicate {
    pub(crate) fn load(
        sandbox: Sandbox,
        source: &str,
        object: Option<&str>,
    ) -> Result<Predicate, Rejected> {
        let started = Instant::now();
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
            instances: 0,
            outcome: Outcome::Ok,
            message: None,
            output_dropped_bytes: 0,
        };
        let result = instantiate_and_load(&sandbox, source, object, &mut audit);
        audit.wall_seconds += started.elapsed().as_secs_f64();
        match result {
            Ok((live, info)) => {
                audit.function = info.function.clone();
                Ok(Predicate {
                    sandbox,
                    source: source.to_owned(),
                    object: object.map(str::to_owned),
                    info,
                    live: Some(live),
                    audit,
                    fuel_samples: Vec::new(),
                })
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

    pub fn info(&self) -> &LoadInfo {
        &self.info
    }

    pub fn source(&self) -> &str {
        &self.source
    }

    /// The audit so far: loading plus every `evaluate` call.
    pub fn audit(&self) -> Audit {
        let mut a = self.audit.clone();
        a.fuel = FuelStats::from_samples(&self.fuel_samples);
        a
    }

    /// What the guest printed (capped by `Limits::output_bytes`) on its current instance.
    pub fn output(&self) -> String {
        self.live
            .as_ref()
            .map(|l| String::from_utf8_lossy(&l.store.data().output).into_owned())
            .unwrap_or_default()
    }

    /// Evaluates every point. Never fails as a whole: a point the predicate cannot
    /// answer is a [`Verdict::Error`], and a trap on one point costs only that point
    /// (evaluation resumes on a fresh instance). Only a batch-wide limit (the batch's
    /// fuel, the deadline) leaves later points [`PointError::NotRun`].
    pub fn evaluate(&mut self, points: &[[f64; 3]]) -> Evaluation {
        let started = Instant::now();
        let limits = self.sandbox.limits().clone();
        let deadline = started + limits.deadline;
        let n = points.len();
        let mut verdicts = vec![Verdict::Error(PointError::NotRun); n];
        let mut fuel = vec![0u64; n];
        let mut batch_left = limits.fuel_per_batch;
        let mut outcome = Outcome::Ok;
        let mut limit_message: Option<String> = None;
        let mut first_error: Option<String> = None;
        let mut i = 0;
        let mut traps = 0u32;
        let stop =
            |kind: PointError, msg: String, outcome: &mut Outcome, lm: &mut Option<String>| {
                if *outcome == Outcome::Ok {
                    *outcome = outcome_of(kind);
                    *lm = Some(msg);
                }
            };

        while i < n {
            let now = Instant::now();
            if now >= deadline {
                stop(
                    PointError::Deadline,
                    format!(
                        "the deadline of {:?} passed after {i} of {n} points",
                        limits.deadline
                    ),
                    &mut outcome,
                    &mut limit_message,
                );
                for v in &mut verdicts[i..] {
                    *v = Verdict::Error(PointError::Deadline);
                }
                break;
            }
            if self.live.is_none() {
                match instantiate_and_load(
                    &self.sandbox,
                    &self.source,
                    self.object.as_deref(),
                    &mut self.audit,
                ) {
                    Ok((live, _)) => self.live = Some(live),
                    Err((o, m)) => {
                        // The same source loaded before; failing now means a limit.
                        let kind = match o {
                            Outcome::OutOfFuel => PointError::OutOfFuel,
                            Outcome::MemoryLimit => PointError::MemoryLimit,
                            Outcome::Deadline => PointError::Deadline,
                            Outcome::StackOverflow => PointError::StackOverflow,
                            _ => PointError::Trap,
                        };
                        stop(
                            kind,
                            format!("reloading after a trap failed: {m}"),
                            &mut outcome,
                            &mut limit_message,
                        );
                        break;
                    }
                }
            }
            let live = self.live.as_mut().unwrap();
            let end = (i + CHUNK).min(n);
            let chunk = &points[i..end];
            let ticks = ((deadline - now).as_micros() / EPOCH_TICK.as_micros()).max(1) as u64;
            match run_chunk(live, chunk, limits.fuel_per_point, batch_left, ticks) {
                Ok(res) => {
                    for (k, code) in res.codes.iter().enumerate() {
                        verdicts[i + k] = Verdict::from_guest(*code);
                        fuel[i + k] = res.used.get(k).copied().unwrap_or(0);
                    }
                    if let Some(&k) = res.memory_denied.first() {
                        let at = i + k as usize;
                        stop(
                            PointError::MemoryLimit,
                            format!(
                                "point {at} {:?}: asked for more than the {} MiB memory limit",
                                points[at],
                                limits.memory_bytes >> 20
                            ),
                            &mut outcome,
                            &mut limit_message,
                        );
                    }
                    for k in &res.memory_denied {
                        verdicts[i + *k as usize] = Verdict::Error(PointError::MemoryLimit);
                    }
                    batch_left = res.batch_left;
                    if first_error.is_none() && !res.message.is_empty() {
                        first_error = Some(offset_message(&res.message, i));
                    }
                    i = end;
                }
                Err(t) => {
                    for k in 0..t.failed_at {
                        verdicts[i + k] = Verdict::from_guest(t.codes[k]);
                        fuel[i + k] = t.used.get(k).copied().unwrap_or(0);
                    }
                    batch_left = t.batch_left;
                    let (kind, msg) = (t.kind, t.message);
                    let at = i + t.failed_at;
                    self.audit.output_dropped_bytes += live.store.data().output_dropped;
                    self.live = None; // a trapped instance is dead: never reuse it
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
        for (v, f) in verdicts.iter().zip(&fuel) {
            match v {
                Verdict::Forbidden => self.audit.forbidden += 1,
                Verdict::Allowed => self.audit.allowed += 1,
                Verdict::Error(_) => self.audit.errors += 1,
            }
            if !matches!(v, Verdict::Error(PointError::NotRun)) {
                self.fuel_samples.push(*f);
            }
        }
        self.audit.points += n as u64;
        self.audit.wall_seconds += started.elapsed().as_secs_f64();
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
}

fn outcome_of(kind: PointError) -> Outcome {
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
                return format!("point {} {tail}", k + offset);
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
) -> Result<ChunkResult, ChunkTrap> {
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
        let budget = live.store.data_mut().meter.start(per_point, batch_left);
        live.store.set_fuel(budget)?;
        live.store.set_epoch_deadline(ticks);
        Ok(())
    })();
    if let Err(e) = setup {
        return Err(ChunkTrap {
            codes: vec![],
            used: vec![],
            batch_left,
            failed_at: 0,
            failed_fuel: 0,
            kind: PointError::Trap,
            message: format!("host error: {e:#}"),
            batch_wide: true,
        });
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
            let message = read_message(live).unwrap_or_default();
            Ok(ChunkResult {
                codes,
                memory_denied: live.store.data().meter.memory_denied.clone(),
                used,
                batch_left: live.store.data().meter.batch_left,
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
            let (kind, msg) = classify(&err, live.store.data());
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
            Err(ChunkTrap {
                codes,
                used,
                batch_left,
                failed_at,
                failed_fuel,
                kind,
                message: msg,
                batch_wide,
            })
        }
    }
}

/// Maps a wasm-level failure to what the user should hear.
fn classify(err: &wasmtime::Error, state: &HostState) -> (PointError, String) {
    if err.downcast_ref::<BatchFuelExhausted>().is_some() {
        return (
            PointError::OutOfFuel,
            "the batch's fuel budget is used up".into(),
        );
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

fn read_message(live: &mut Live) -> Result<String> {
    let ptr = live.msg_ptr.call(&mut live.store, ())?;
    let len = live.msg_len.call(&mut live.store, ())?;
    let mut buf = vec![0u8; len as usize];
    live.memory.read(&live.store, ptr as usize, &mut buf)?;
    Ok(String::from_utf8_lossy(&buf).into_owned())
}

/// Makes a fresh instance and loads `source` into it, charging `audit`.
fn instantiate_and_load(
    sandbox: &Sandbox,
    source: &str,
    object: Option<&str>,
    audit: &mut Audit,
) -> Result<(Live, LoadInfo), (Outcome, String)> {
    let inner = &sandbox.inner;
    let limits = &inner.limits;
    let mut store = inner
        .fresh_store()
        .map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    let fail = |e: wasmtime::Error, store: &Store<HostState>| -> (Outcome, String) {
        let (kind, msg) = classify(&e, store.data());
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
    let step = (|| -> Result<(i32, u32, u32, u32)> {
        let src_ptr = alloc.call(&mut store, source.len() as u32)?;
        memory.write(&mut store, src_ptr as usize, source.as_bytes())?;
        let obj_ptr = alloc.call(&mut store, object.len().max(1) as u32)?;
        memory.write(&mut store, obj_ptr as usize, object.as_bytes())?;
        let points_buf = alloc.call(&mut store, (CHUNK * 24) as u32)?;
        let out_buf = alloc.call(&mut store, CHUNK as u32)?;
        let status = load.call(
            &mut store,
            (src_ptr, source.len() as u32, obj_ptr, object.len() as u32),
        )?;
        Ok((status, points_buf, out_buf, 0))
    })();
    let (status, points_buf, out_buf, _) = match step {
        Ok(v) => v,
        Err(e) => {
            let r = fail(e, &store);
            audit.load_fuel += limits
                .fuel_load
                .saturating_sub(store.get_fuel().unwrap_or(0));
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
    };
    let message = read_message(&mut live).map_err(|e| (Outcome::Trap, format!("{e:#}")))?;
    if status != 0 {
        audit.load_fuel += limits
            .fuel_load
            .saturating_sub(live.store.get_fuel().unwrap_or(0));
        return Err((Outcome::LoadError, message));
    }
    let mut lines = message.lines();
    let function = lines.next().unwrap_or_default().to_owned();
    let bbox_function = lines.next().filter(|l| !l.is_empty()).map(str::to_owned);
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
                    v[k] = f64::from_le_bytes(c.try_into().unwrap());
                }
                info.bbox = Some(v);
            }
            Ok(_) => info.bbox_error = Some(read_message(&mut live).unwrap_or_default()),
            Err(e) => {
                let r = fail(e, &live.store);
                audit.load_fuel += limits
                    .fuel_load
                    .saturating_sub(live.store.get_fuel().unwrap_or(0));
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
    audit.load_fuel += limits
        .fuel_load
        .saturating_sub(live.store.get_fuel().unwrap_or(0));
    audit.peak_memory_bytes = audit
        .peak_memory_bytes
        .max(live.store.data().memory.peak as u64);
    Ok((live, info))
}
