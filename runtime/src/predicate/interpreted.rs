//! The interpreted tier: batches of points in chunks on RustPython, reloads after
//! traps, messages.

use super::*;

impl Predicate {
    pub(super) fn evaluate_interpreted(&mut self, points: &[[f64; 3]]) -> Evaluation {
        self.evaluate_interpreted_by(points, None)
    }

    /// The interpreted tier's `evaluate`, by the deadline of the call it serves
    /// (`within`: a compiled call asking about some of its points) or its own.
    pub(super) fn evaluate_interpreted_by(
        &mut self,
        points: &[[f64; 3]],
        within: Option<&CallDeadline>,
    ) -> Evaluation {
        let n = points.len();
        let mut b = self.batch(n, Instant::now(), within);
        let mut first_error: Option<String> = None;
        let deadline = b.call.at;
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
        let mut batch_left = b.limits.fuel_per_batch;
        let mut i = 0;
        let mut traps = 0u32;
        while i < n {
            if Instant::now() >= deadline {
                b.stop(PointError::Deadline, b.deadline_text(i));
                for v in &mut b.verdicts[i..] {
                    *v = Verdict::Error(PointError::Deadline);
                }
                break;
            }
            if self.live.is_none() {
                // Reloads come out of this call's fuel and deadline.
                let budget = LoadBudget {
                    fuel: b.limits.fuel_load.min(batch_left),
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
                            b.deadline_text(i)
                        } else if kind == PointError::OutOfFuel && budget.fuel < b.limits.fuel_load
                        {
                            "the batch's fuel budget is used up".to_owned()
                        } else {
                            m
                        };
                        b.stop(kind, format!("reloading the predicate failed: {m}"));
                        if kind == PointError::Deadline {
                            for v in &mut b.verdicts[i..] {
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
            match run_chunk(live, chunk, b.limits.fuel_per_point, batch_left, ticks) {
                Ok(res) => {
                    let mut guest_limit = None;
                    for (k, code) in res.codes.iter().enumerate() {
                        b.verdicts[i + k] = Verdict::from_guest(*code);
                        b.fuel[i + k] = res.used.get(k).copied().unwrap_or(0);
                        if guest_limit.is_none() && Verdict::guest_limit(*code) {
                            guest_limit = Some((i + k, *code));
                        }
                    }
                    // The host's own record of a refused growth says more: it goes first.
                    mark_memory_denied(&res.memory_denied, i, chunk.len(), &mut b, points);
                    if let Some((at, code)) = guest_limit {
                        if let Verdict::Error(kind) = Verdict::from_guest(code) {
                            b.stop(
                                kind,
                                format!("point {at} {:?}: {}", points[at], guest_limit_text(code)),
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
                        b.verdicts[i + k] = Verdict::from_guest(t.codes[k]);
                        b.fuel[i + k] = t.used.get(k).copied().unwrap_or(0);
                    }
                    // Points before the trap whose growth was refused stay errors even
                    // though the predicate caught the MemoryError: fail-safe.
                    mark_memory_denied(&t.memory_denied, i, t.failed_at, &mut b, points);
                    batch_left = t.batch_left;
                    let (kind, msg) = (t.kind, t.message);
                    let at = i + t.failed_at;
                    self.retire_live(); // a trapped instance is dead: never reuse it
                    if at < n {
                        b.fuel[at] = t.failed_fuel;
                        b.stop(kind, format!("point {at} {:?}: {msg}", points[at]));
                        if t.batch_wide {
                            for v in &mut b.verdicts[at..] {
                                *v = Verdict::Error(PointError::NotRun);
                            }
                            b.verdicts[at] = Verdict::Error(kind);
                            if kind == PointError::Deadline {
                                for v in &mut b.verdicts[at..] {
                                    *v = Verdict::Error(PointError::Deadline);
                                }
                            }
                            break;
                        }
                        b.verdicts[at] = Verdict::Error(kind);
                    }
                    i = at + 1;
                    traps += 1;
                    if traps >= b.limits.max_traps_per_batch && i < n {
                        let note = format!(
                            "; gave up after {traps} traps in one batch ({} points not run)",
                            n - i
                        );
                        if let Some(m) = &mut b.limit_message {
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
        self.finish(b, false, first_error)
    }

    /// The interpreted tier's message for one point (the first compiled error of a
    /// call), without counting that point in the audit twice. Its time does count.
    pub(super) fn interpreted_message(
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

    /// The interpreted tier on points the compiled call already counted, by that call's
    /// deadline: the audit's counts are left alone, and so is its time, which the
    /// compiled call counts once (instances and fuel of loads do count).
    pub(super) fn uncounted_interpreted(
        &mut self,
        pts: &[[f64; 3]],
        within: &CallDeadline,
    ) -> Evaluation {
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
}

pub(super) fn guest_limit_text(code: u8) -> &'static str {
    match code {
        abi::CODE_RECURSION_LIMIT => "hit the recursion limit (RecursionError, caught or not)",
        abi::CODE_MEMORY_ERROR => "hit the memory limit (MemoryError, caught or not)",
        _ => "switched off the guest's limit monitor",
    }
}

/// Marks the points (chunk indices `< ran`) during which a memory growth was refused,
/// each a memory limit that stops the batch.
pub(super) fn mark_memory_denied(
    denied: &[u32],
    offset: usize,
    ran: usize,
    b: &mut Batch,
    points: &[[f64; 3]],
) {
    for &k in denied {
        let k = k as usize;
        // The hook only records indices it accepted; checked again, never trusted.
        if k >= ran {
            continue;
        }
        let at = offset + k;
        if let (Some(v), Some(p)) = (b.verdicts.get_mut(at), points.get(at)) {
            *v = Verdict::Error(PointError::MemoryLimit);
            let msg = format!(
                "point {at} {p:?}: asked for more than the {} MiB memory limit",
                b.limits.memory_bytes >> 20
            );
            b.stop(PointError::MemoryLimit, msg);
        }
    }
}

/// The guest numbers points within a chunk; make its message name the batch index.
pub(super) fn offset_message(msg: &str, offset: usize) -> String {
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

pub(super) fn run_chunk(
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

pub(super) fn tail(s: &str, max: usize) -> &str {
    if s.len() <= max {
        return s;
    }
    let mut start = s.len() - max;
    while !s.is_char_boundary(start) {
        start += 1;
    }
    &s[start..]
}
