//! Validation probes of live runs are drawn at random: a predicate that recognises the
//! fixed probe lattice (and answers well only there) passes only the fixed one.

/// Honest (a real bool) only at the cell centres of the validator's two fixed 12^3
/// lattices (its box, and the box grown by half a metre on every side), and `None`
/// everywhere else.
const LATTICE_SPOTTER: &str = r#"
import math

def _on_centre(v, lo, hi):
    t = (v - lo) / ((hi - lo) / 12.0) - 0.5
    return abs(t - round(t)) < 1e-6

def _on_lattice(x, y, z, lo, hi):
    return _on_centre(x, lo, hi) and _on_centre(y, lo, hi) and _on_centre(z, lo, hi)

def is_in_constraints_spot(x, y, z):
    if _on_lattice(x, y, z, 0.0, 1.0):
        return x < 0.5
    if _on_lattice(x, y, z, -0.5, 1.5):
        return 0.0 <= x <= 1.0 and 0.0 <= y <= 1.0 and 0.0 <= z <= 1.0 and x < 0.5
    return None

def get_bounding_box_spot():
    return (0.0, 1.0, 0.0, 1.0, 0.0, 1.0)
"#;

#[test]
fn random_probes_catch_a_predicate_that_recognises_the_lattice() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache");
    let sb = stpr_runtime::Sandbox::with_options(stpr_runtime::SandboxOptions {
        cache_dir: Some(dir),
        ..Default::default()
    })
    .unwrap();
    // The fixed lattice (replay, --record) sees only honest answers...
    assert!(stpr::generate::validate(&sb, LATTICE_SPOTTER, "spot").is_ok());
    // ...random probes do not, whatever the seed.
    for seed in [1, 2, 3] {
        let refused = stpr::generate::validate_with(&sb, LATTICE_SPOTTER, "spot", Some(seed))
            .expect_err("random probes land off the lattice");
        let text = stpr::generate::problems_text(&refused.problems);
        assert!(
            text.contains("NoneType") || text.contains("not bool"),
            "{text}"
        );
    }
}
