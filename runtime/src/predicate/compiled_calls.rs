//! The compiled tier: its evaluate, lowering and compiling at the load, the two-lane
//! pass, the checks that the compiled module is the predicate the interpreter loaded.

use super::*;

impl Predicate {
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
    pub(super) fn evaluate_compiled(&mut self, points: &[[f64; 3]]) -> Evaluation {
        // The switch's compile, if due, is part of this call's time.
        let started = Instant::now();
        self.pair_when_worth_it();
        let n = points.len();
        let mut b = self.batch(n, started, None);
        let mut first_error: Option<(usize, u8)> = None;
        let deadline = b.call.at;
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
            live.store.set_fuel(b.limits.fuel_per_batch)?;
            Ok(live)
        });
        let CompiledLive {
            mut store,
            instance,
        } = match setup {
            Ok(v) => v,
            Err(e) => {
                b.outcome = Outcome::Trap;
                b.limit_message = Some(format!("instantiating the compiled predicate: {e:#}"));
                return self.finish(b, true, None);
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
                b.outcome = Outcome::Deadline;
                b.limit_message = Some(b.deadline_text(i));
                b.verdicts[i..].fill(Verdict::Error(PointError::Deadline));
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
            b.fuel[i..i + ran].fill(share);
            let (dst, codes) = (&mut b.verdicts[i..i + ran], &out[..ran]);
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
                    PointError::Deadline => b.deadline_text(at),
                    _ => format!(
                        "point {at} {:?}: {msg}",
                        points.get(at).copied().unwrap_or_default()
                    ),
                };
                b.outcome = outcome_of(kind);
                b.limit_message = Some(msg);
                let rest = if kind == PointError::Deadline {
                    PointError::Deadline
                } else {
                    PointError::NotRun
                };
                b.verdicts[at..].fill(Verdict::Error(rest));
                if at < n {
                    b.verdicts[at] = Verdict::Error(kind);
                }
                break;
            }
            i = end;
        }
        self.audit.peak_memory_bytes = self
            .audit
            .peak_memory_bytes
            .max(store.data().memory.peak as u64);
        if b.limit_message.is_none() {
            self.compiled_live = Some(CompiledLive { store, instance });
        }
        if !ask.is_empty() {
            let pts: Vec<[f64; 3]> = ask.iter().map(|&k| points[k]).collect();
            let e = self.uncounted_interpreted(&pts, &b.call);
            for (j, &k) in ask.iter().enumerate() {
                b.verdicts[k] = e.verdicts[j];
                b.fuel[k] = b.fuel[k].saturating_add(e.fuel[j]);
                if first_error.is_none()
                    && matches!(
                        e.verdicts[j],
                        Verdict::Error(PointError::Raised | PointError::NotBool)
                    )
                {
                    first_error = Some((k, abi::CODE_RAISED));
                }
            }
            if b.outcome == Outcome::Ok && e.outcome != Outcome::Ok {
                b.outcome = e.outcome;
                b.limit_message = e.message.map(|m| {
                    format!(
                        "asking the interpreted tier about points where an int left 64 bits: {m}"
                    )
                });
            }
        }
        for r in slow {
            for &f in &b.fuel[r] {
                self.fuel_samples.add(f, 1);
            }
        }
        // The compiled module only knows "raised" or "not a bool": Python's own text
        // comes from running that one point on the interpreted tier.
        let first_error = first_error.map(|(at, code)| {
            let (m, e) = self.interpreted_message(points[at], at, code, &b.call);
            // The interpreter hit a limit there (a memory bomb the compiled code never
            // builds): its more specific error and outcome stand.
            if let (Some(v @ Verdict::Error(k)), Outcome::Ok) = (e.verdicts.first(), b.outcome) {
                if e.outcome != Outcome::Ok
                    && !matches!(k, PointError::Raised | PointError::NotBool)
                {
                    b.verdicts[at] = *v;
                    b.outcome = e.outcome;
                    b.limit_message = Some(m.clone());
                }
            }
            m
        });
        self.finish(b, true, first_error)
    }
}

/// The compiled tier's first half: the interval guest lowers the source to IR in a
/// fresh instance (it parses it with the parser RustPython compiles it with; the host
/// never parses predicate text), the host compiles the IR (or finds it compiled
/// already). Either step is skipped once `refused` says the interpreted load failed.
pub(super) fn lower_and_compile(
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

pub(super) fn compile_ir(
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
    pub(super) fn pair_when_worth_it(&mut self) {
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

/// The compiled tier's second half: the compiled module must be the predicate the
/// interpreter loaded, within the limits.
pub(super) fn check_compiled(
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

/// The interval guest's `stpr_lower_ir` on a fresh instance of its own (a trap there
/// costs nothing but the compiled tier). Its fuel (added to `load_fuel`) counts as
/// load fuel. That guest has no interpreter: an instance of the Python guest, only to
/// parse, was most of a load's critical path.
pub(super) fn lower_in_guest(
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
pub(super) fn compiled_bbox_matches(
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
