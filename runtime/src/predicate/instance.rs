//! Guest instances: the state right after a load (`Pristine`), reading the guest's
//! message, making an instance and loading the source into it.

use super::*;

impl Snapshot {
    /// The snapshot of `live`, an instance no point has run on.
    pub(super) fn of(sandbox: &Sandbox, live: &Live) -> Snapshot {
        Pristine::capture(sandbox, live).map_or(Snapshot::Off, Snapshot::Taken)
    }
}

impl Pristine {
    pub(super) fn capture(sandbox: &Sandbox, live: &Live) -> Result<Pristine> {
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
    pub(super) fn restore(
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

/// The guest's current message, bounds-checked and capped before anything is allocated.
pub(super) fn read_message(live: &mut Live) -> Result<String> {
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
pub(super) fn instantiate_and_load(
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
            if f.starts_with(super::PREDICATE_PREFIX)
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
