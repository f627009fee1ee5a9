//! Loading a predicate: the source on the interpreted tier, the lowering and the
//! compile for the compiled one, the load's budget, kept loads.

use super::*;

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
        // The whole load, its translation check included, ends by this.
        let load_deadline = started + limits.deadline.min(limits.predicate_time);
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
                deadline: load_deadline,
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
                    p.check_translation(load_deadline);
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
}
