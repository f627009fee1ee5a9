//! What a call may use: the native stack guest code runs on, the call's deadline.

use super::*;

/// Native stack a thread running guest code needs (see [`on_guest_stack`]).
pub(super) fn guest_stack_size(limits: &Limits) -> usize {
    limits.max_wasm_stack.saturating_add(HOST_STACK_HEADROOM)
}

/// Runs `f` where at least `max_wasm_stack` plus headroom of native stack is free:
/// on the calling thread when it has that much left, else on a fresh thread with a
/// stack that large. wasmtime stops wasm at `max_wasm_stack` but does not check that
/// the calling thread has that much stack: on a small thread (2 MiB is Rust's default)
/// deep wasm recursion would overflow the host's stack and abort the process. A scoped
/// thread costs tens of microseconds: small next to a load or a batch, large next to
/// a box query, which is why a thread with room (the main one) runs `f` itself.
pub(crate) fn on_guest_stack<R: Send>(
    limits: &Limits,
    f: impl FnOnce() -> R + Send,
) -> std::result::Result<R, String> {
    let size = guest_stack_size(limits);
    if stacker::remaining_stack().is_some_and(|left| left >= size) {
        return Ok(f());
    }
    std::thread::scope(|scope| {
        let handle = std::thread::Builder::new()
            .name("stpr-guest".into())
            .stack_size(size)
            .spawn_scoped(scope, f)
            .map_err(|e| format!("could not start the sandbox's worker thread: {e}"))?;
        match handle.join() {
            Ok(r) => Ok(r),
            // A panic here is a bug in the host code: keep it a panic.
            Err(p) => std::panic::resume_unwind(p),
        }
    })
}

impl CallDeadline {
    pub(crate) fn new(limits: &Limits, spent: Duration, started: Instant) -> CallDeadline {
        let left = limits.predicate_time.saturating_sub(spent);
        CallDeadline {
            at: started + limits.deadline.min(left),
            budget_binds: left <= limits.deadline,
            deadline: limits.deadline,
            budget: limits.predicate_time,
        }
    }

    /// Why the call stopped after `i` of its `n` points.
    pub(super) fn text(&self, i: usize, n: usize) -> String {
        self.text_for(i, n, "points")
    }

    /// Why the call stopped after `i` of its `n` points, boxes, ... (`what`).
    pub(crate) fn text_for(&self, i: usize, n: usize, what: &str) -> String {
        if self.budget_binds {
            format!(
                "the predicate's time budget of {:?} (all calls together) is used up after {i} of {n} {what}",
                self.budget
            )
        } else {
            format!(
                "the deadline of {:?} passed after {i} of {n} {what}",
                self.deadline
            )
        }
    }
}

pub(crate) fn outcome_of(kind: PointError) -> Outcome {
    match kind {
        PointError::OutOfFuel => Outcome::OutOfFuel,
        PointError::MemoryLimit => Outcome::MemoryLimit,
        PointError::Deadline => Outcome::Deadline,
        PointError::StackOverflow => Outcome::StackOverflow,
        _ => Outcome::Trap,
    }
}
