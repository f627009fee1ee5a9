//! One call's result as it is built, the same for both tiers: [`Predicate::batch`]
//! opens it (every point not run yet, the call's deadline), the tier fills it in, and
//! [`Predicate::finish`] counts it into the audit and hands back the [`Evaluation`].

use super::*;

/// One `evaluate` call's result while its tier builds it.
pub(super) struct Batch {
    /// When the call started: its time counts from here.
    pub(super) started: Instant,
    /// When the call must end, and the words for it.
    pub(super) call: CallDeadline,
    /// The sandbox's limits the call runs under.
    pub(super) limits: Limits,
    /// One verdict per point: `NotRun` until the point runs.
    pub(super) verdicts: Vec<Verdict>,
    /// Fuel per point: 0 until the point runs.
    pub(super) fuel: Vec<u64>,
    /// `Ok` until a limit or a trap stops the call.
    pub(super) outcome: Outcome,
    /// What stopped the call, when something did.
    pub(super) limit_message: Option<String>,
}

impl Batch {
    /// Why the call stopped at its deadline after `i` of its points.
    pub(super) fn deadline_text(&self, i: usize) -> String {
        self.call.text(i, self.verdicts.len())
    }

    /// Records the limit (or trap) `kind` that stops the call, with its message,
    /// unless one did already: the first stands.
    pub(super) fn stop(&mut self, kind: PointError, msg: String) {
        if self.outcome == Outcome::Ok {
            self.outcome = outcome_of(kind);
            self.limit_message = Some(msg);
        }
    }
}

impl Predicate {
    /// The result of a call on `n` points that started at `started`, before any point
    /// ran: by the deadline of the call it serves (`within`) or by its own.
    pub(super) fn batch(&self, n: usize, started: Instant, within: Option<&CallDeadline>) -> Batch {
        let limits = self.sandbox.limits().clone();
        let call = within
            .cloned()
            .unwrap_or_else(|| CallDeadline::new(&limits, self.spent, started));
        Batch {
            started,
            call,
            limits,
            verdicts: vec![Verdict::Error(PointError::NotRun); n],
            fuel: vec![0u64; n],
            outcome: Outcome::Ok,
            limit_message: None,
        }
    }

    /// The audit's share of one call, and the call's result.
    /// Counts the call into the audit. `fuel_tallied`: the caller already added the
    /// points' fuel to the tally (the compiled tier does, a run per chunk).
    /// `first_error`: the first per-point error's message, the call's message when no
    /// limit stopped it.
    pub(super) fn finish(
        &mut self,
        batch: Batch,
        fuel_tallied: bool,
        first_error: Option<String>,
    ) -> Evaluation {
        let Batch {
            started,
            verdicts,
            fuel,
            outcome,
            limit_message,
            ..
        } = batch;
        let n = verdicts.len();
        let forbidden = verdicts
            .iter()
            .filter(|v| **v == Verdict::Forbidden)
            .count();
        let allowed = verdicts.iter().filter(|v| **v == Verdict::Allowed).count();
        self.audit.forbidden += forbidden as u64;
        self.audit.allowed += allowed as u64;
        self.audit.errors += (n - forbidden - allowed) as u64;
        if !fuel_tallied {
            for (v, f) in verdicts.iter().zip(&fuel) {
                if !matches!(v, Verdict::Error(PointError::NotRun | PointError::Deadline)) || *f > 0
                {
                    self.fuel_samples.add(*f, 1);
                }
            }
        }
        self.audit.points += n as u64;
        let took = started.elapsed();
        self.spent += took;
        self.audit.wall_seconds += took.as_secs_f64();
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
