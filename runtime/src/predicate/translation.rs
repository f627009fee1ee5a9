//! Translation validation at load: both tiers answer one probe set.

use super::*;

impl Predicate {
    /// Translation validation, as defence in depth behind the lowering's tests: before
    /// its compiled module answers anything, the module and the interpreter answer
    /// [`translation_probes`]; on any difference the predicate runs interpreted and
    /// `tier_reason` names the point. Points where either tier hit a limit prove
    /// nothing and are skipped. The probes are part of the load: their time counts,
    /// their verdicts do not, and the interpreter answers them by the load's deadline
    /// (`load_deadline`), not by a call's of its own.
    pub(super) fn check_translation(&mut self, load_deadline: Instant) {
        let started = Instant::now();
        let probes = translation_probes(self.info.bbox);
        let limits = self.sandbox.limits().clone();
        let saved = (self.audit.clone(), self.fuel_samples.mark(), self.spent);
        let answers = on_guest_stack(&limits, || {
            let compiled = self.evaluate_compiled(&probes);
            let mut call = CallDeadline::new(&limits, self.spent, Instant::now());
            call.at = call.at.min(load_deadline);
            let interpreted = self.uncounted_interpreted(&probes, &call);
            (compiled.verdicts, interpreted.verdicts)
        });
        let (instances, peak) = (self.audit.instances, self.audit.peak_memory_bytes);
        let took = started.elapsed();
        self.translation_check_time = Some(took);
        self.audit = saved.0;
        self.fuel_samples.rewind(saved.1);
        self.spent = saved.2 + took;
        self.audit.wall_seconds += took.as_secs_f64();
        self.audit.instances = instances;
        self.audit.peak_memory_bytes = peak;
        let answered = |v: &Verdict| {
            matches!(
                v,
                Verdict::Allowed
                    | Verdict::Forbidden
                    | Verdict::Error(PointError::Raised | PointError::NotBool)
            )
        };
        let differ = match &answers {
            Ok((c, i)) => c
                .iter()
                .zip(i)
                .zip(&probes)
                .find(|((a, b), _)| answered(a) && answered(b) && a != b)
                .map(|((a, b), p)| {
                    format!(
                        "the compiled and interpreted tiers differ at ({}, {}, {}): compiled {a:?}, interpreted {b:?}",
                        p[0], p[1], p[2]
                    )
                }),
            Err(e) => Some(format!("the translation check could not run: {e}")),
        };
        if let Some(why) = differ {
            self.compiled = None;
            self.compiled_live = None;
            self.audit.tier = TierUsed::Interpreted;
            self.audit.tier_reason = Some(why);
        }
    }
}

/// How many points the load's translation check asks both tiers.
pub fn translation_probe_count() -> usize {
    translation_probes(None).len()
}

/// The translation check's points: a grid over the bounding box (or a default room
/// when there is none), scattered points inside it, and special values on each axis.
pub(crate) fn translation_probes(bbox: Option<[f64; 6]>) -> Vec<[f64; 3]> {
    let b = bbox.unwrap_or([-10.0, 10.0, -10.0, 10.0, -1.0, 3.0]);
    let at = |axis: usize, t: f64| b[2 * axis] + (b[2 * axis + 1] - b[2 * axis]) * t;
    let mut pts = Vec::new();
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                let t = |n: i32| f64::from(n) / 3.0;
                pts.push([at(0, t(i)), at(1, t(j)), at(2, t(k))]);
            }
        }
    }
    // A fixed low-discrepancy sequence: the same probes on every load.
    for n in 1..=64 {
        let t = f64::from(n);
        pts.push([
            at(0, (t * 0.618_033_988_749_895).fract()),
            at(1, (t * 0.754_877_666_246_693).fract()),
            at(2, (t * 0.569_840_290_998_053).fract()),
        ]);
    }
    let centre = [at(0, 0.5), at(1, 0.5), at(2, 0.5)];
    let special = [
        0.0,
        -0.0,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        1e308,
        -1e308,
        5e-324,
    ];
    for axis in 0..3 {
        for v in special {
            let mut p = centre;
            p[axis] = v;
            pts.push(p);
        }
    }
    for v in &special[..5] {
        pts.push([*v; 3]);
    }
    pts
}
