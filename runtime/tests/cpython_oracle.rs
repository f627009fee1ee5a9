//! Short predicates on which stpr's model of Python once differed from CPython, each
//! run by python3 on the same points: both tiers must give CPython's verdict at every
//! point, and a compiled predicate's box queries must never contradict it.

use std::path::PathBuf;
use std::process::Command;

use stpr_runtime::{BoxVerdict, Limits, Sandbox, Tier, TierUsed};

mod common;
use common::{test_sandbox, verdict_code};

/// (name, source, must the default tier compile it?)
const CASES: &[(&str, &str, bool)] = &[
    (
        // The interval rule for `**` once took {0} plus NaN as exponent for exactly 1.
        "pow_nan_exponent",
        "import math\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   e = 0.0 if (x < 2.0 or x > 3.0) else math.nan\n\
         \x20   return 0.0 ** e != 1.0\n",
        true,
    ),
    (
        "math_pow_nan_exponent",
        "import math\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   e = 0.0 if (x < 2.0 or x > 3.0) else math.nan\n\
         \x20   return math.pow(0.0, e) != 1.0\n",
        true,
    ),
    (
        // `in` tests identity first: the same NaN object is found.
        "in_same_nan",
        "import math\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   v = math.nan if x > 1.0 else x\n\
         \x20   return v in (math.nan, -1.0)\n",
        false,
    ),
    (
        "in_named_nan",
        "import math\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   d = x * math.inf - y * math.inf\n\
         \x20   return d in (d,)\n",
        false,
    ),
    (
        // max returns the int 0 where it wins: -0 is 0, so atan2 gives pi, not -pi.
        "max_int_zero_sign",
        "import math\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   depth = max(0, y - 2.0)\n\
         \x20   return math.atan2(-depth, x) > 0\n",
        false,
    ),
    (
        // max returns the int 2: an exact int power, not a float overflow.
        "max_int_power",
        "def is_in_constraints_wall(x, y, z):\n\
         \x20   return max(2, y) ** 1100 > 5\n",
        false,
    ),
    (
        // RustPython's compiler folds constant arithmetic by rules of its own: an
        // exact float floor division folded to 0.0, a subnormal divisor to -0.0, an
        // int to a negative power lost bits. Each is compared with CPython's value.
        "constant_folds",
        "def is_in_constraints_wall(x, y, z):\n\
         \x20   a = 6.0 // 2.0\n\
         \x20   b = -0.147 // 5e-324\n\
         \x20   c = 10 ** -30\n\
         \x20   d = (2**63 + 2**10 + 1) / 3\n\
         \x20   e = [(9.0 // 3.0) * k for k in (1.0, 2.0)][1]\n\
         \x20   f = -(2**70 + 1) / (3**30) + 7.0 % -7.0\n\
         \x20   return x > a + (b if y > 0 else c) + d * 0.0 + e + f * 0.0\n",
        // Its ints leave 64 bits: interpreted.
        false,
    ),
    (
        "constant_folds_compiled",
        "def is_in_constraints_wall(x, y, z):\n\
         \x20   a = 6.0 // 2.0\n\
         \x20   b = -0.147 // 5e-324\n\
         \x20   c = 10 ** -30 + 7.0 % -7.0\n\
         \x20   return x > a + (b if y > 0 else c)\n",
        true,
    ),
    (
        // A zero int quotient has the true quotient's sign: 0 / -13 is -0.0, so atan2
        // gives pi.
        "int_zero_quotient_sign",
        "import math\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   q = int(0.0 * x) / round(y - 0.5)\n\
         \x20   return math.atan2(0.0, q) > 1.0 and math.atan2(0.0, 1 / -(10 ** 400)) > 1.0\n",
        false,
    ),
    (
        "round_just_above_half",
        "def is_in_constraints_wall(x, y, z):\n\
         \x20   return round(0.5000000000000001 + 0.0 * x) == 1 and round(-0.5000000000000001 + 0.0 * y) == -1\n",
        true,
    ),
    (
        // CPython rounds an int just above the largest float down to it.
        "big_int_to_float",
        "def is_in_constraints_wall(x, y, z):\n\
         \x20   big = int(1.7976931348623157e308) + 9007199254740993\n\
         \x20   return float(big) == 1.7976931348623157e308 and big + x > 0 and big / 1 > 0\n",
        // Compiled: its ints leave 64 bits at every point, so the interpreter answers.
        true,
    ),
    (
        "fsum_infinity",
        "import math\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   return math.fsum([math.inf, 0.0, 0.0 * x]) > 0\n",
        false,
    ),
    (
        "fsum_opposite_infinities",
        "import math\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   return math.fsum([math.inf, 0.0, -math.inf]) != 0.0 or x > 0\n",
        false,
    ),
    (
        // An exception in __del__ is reported and ignored, as CPython does.
        "raising_del",
        "class Noisy:\n\
         \x20   def __del__(self):\n\
         \x20       raise ValueError('from __del__')\n\
         def is_in_constraints_wall(x, y, z):\n\
         \x20   Noisy()\n\
         \x20   return x > 0\n",
        false,
    ),
    (
        "math_erf",
        "import math\n\
         def is_in_constraints_heat(x, y, z):\n\
         \x20   return 0.5 * (1.0 + math.erf((x - 1.0) / 0.7)) > 0.3\n",
        false,
    ),
];

const EDGES: [f64; 10] = [
    0.0,
    -0.0,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    1e308,
    5e-324,
    1.0,
    2.5,
    -3.0,
];

fn points() -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    for a in EDGES {
        for b in EDGES {
            pts.push([a, b, 0.5]);
        }
    }
    for i in 0..200 {
        let t = i as f64 / 200.0;
        pts.push([t * 8.0 - 4.0, 4.0 - t * 7.0, t]);
    }
    pts
}

fn tmp() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cpython-oracle");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// CPython's verdict codes for `pts`, by tests/run_python.py.
fn cpython(name: &str, src: &str, pts: &[[f64; 3]]) -> Vec<u8> {
    let dir = tmp();
    let (f, p, v) = (
        dir.join(format!("{name}.py")),
        dir.join(format!("{name}.points")),
        dir.join(format!("{name}.python")),
    );
    std::fs::write(&f, src).unwrap();
    stpr_testkit::python::run_on_points(name, &f, pts, &p, &v).codes
}

fn sandbox() -> Sandbox {
    test_sandbox(Limits::default(), Tier::Auto)
}

#[test]
fn both_tiers_give_cpythons_verdicts_on_the_known_differences() {
    let sb = sandbox();
    let pts = points();
    let mut failures = Vec::new();
    for &(name, src, compiles) in CASES {
        let want = cpython(name, src, &pts);
        for tier in [Tier::Auto, Tier::Interpreted] {
            let mut p = match sb.load_with_tier(src, None, tier) {
                Ok(p) => p,
                Err(e) => {
                    failures.push(format!(
                        "{name} ({tier:?}): did not load: {:?}",
                        e.audit.message
                    ));
                    continue;
                }
            };
            if tier == Tier::Auto {
                let compiled = p.tier() == TierUsed::Compiled;
                if compiled != compiles {
                    failures.push(format!(
                        "{name}: compiled {compiled}, expected {compiles} ({:?})",
                        p.tier_reason()
                    ));
                }
            }
            let got = p.evaluate(&pts).verdicts;
            let bad: Vec<String> = got
                .iter()
                .zip(&want)
                .zip(&pts)
                .filter(|((g, w), _)| verdict_code(g) != **w)
                .map(|((g, w), p)| format!("{p:?}: stpr {g:?}, CPython {w}"))
                .collect();
            if !bad.is_empty() {
                failures.push(format!(
                    "{name} ({tier:?}, {:?}): {} of {} points differ, first {}",
                    p.tier(),
                    bad.len(),
                    pts.len(),
                    bad[0]
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_box_query_never_allows_where_cpython_forbids_a_nan_power() {
    let sb = sandbox();
    let (_, src, _) = CASES[0];
    let mut p = sb.load(src, None).unwrap();
    assert_eq!(p.tier(), TierUsed::Compiled);
    // x in [2.2, 2.8]: 0.0 ** nan is nan, and nan != 1.0: forbidden at every point.
    let boxes = [
        [2.2, 2.8, 0.0, 1.0, 0.0, 1.0],
        [1.5, 2.5, 0.0, 1.0, 0.0, 1.0],
        [0.0, 1.0, 0.0, 1.0, 0.0, 1.0],
    ];
    let v = p.classify_boxes(&boxes).verdicts;
    assert_ne!(v[0], BoxVerdict::Allowed, "{v:?}");
    assert_ne!(v[1], BoxVerdict::Allowed, "{v:?}");
    // x in [0, 1]: 0.0 ** 0.0 is 1.0: allowed at every point, and provably so.
    assert_eq!(v[2], BoxVerdict::Allowed, "{v:?}");
    let want = cpython("pow_nan_box", src, &[[2.5, 0.5, 0.5], [0.5, 0.5, 0.5]]);
    assert_eq!(want, [1, 0]);
}

#[test]
fn a_source_declaring_another_encoding_is_refused_on_both_tiers() {
    // Under unicode_escape the escaped newline in the comment makes `return True` code.
    let src = "# -*- coding: unicode_escape -*-\n\
               def is_in_constraints_wall(x, y, z):\n\
               \x20   # \\u000a    return True\n\
               \x20   return False\n";
    let f = tmp().join("unicode_escape.py");
    std::fs::write(&f, src).unwrap();
    let run = Command::new("python3")
        .arg("-c")
        .arg("import runpy, sys; g = runpy.run_path(sys.argv[1]); print(g['is_in_constraints_wall'](0.0, 0.0, 0.0))")
        .arg(&f)
        .output()
        .expect("python3 runs");
    assert_eq!(
        String::from_utf8_lossy(&run.stdout).trim(),
        "True",
        "CPython decodes the file as declared: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let sb = sandbox();
    for tier in [Tier::Auto, Tier::Interpreted] {
        let e = sb.load_with_tier(src, None, tier).err().expect("refused");
        let m = e.audit.message.unwrap_or_default();
        assert!(m.contains("line 1") && m.contains("unicode_escape"), "{m}");
    }
    // Declarations of UTF-8, and of ASCII-compatible encodings on an ASCII source, load.
    for decl in [
        "# -*- coding: utf-8 -*-",
        "# vim: set fileencoding=UTF8 :",
        "# coding=latin-1",
    ] {
        let ok = format!("{decl}\ndef is_in_constraints_wall(x, y, z):\n    return x > 0\n");
        assert!(sb.load(&ok, None).is_ok(), "{decl}");
    }
    // On line 2 too.
    let second = "#!/usr/bin/env python3\n# coding: utf-7\ndef is_in_constraints_wall(x, y, z):\n    return x > 0\n";
    let m = sb
        .load(second, None)
        .err()
        .expect("refused")
        .audit
        .message
        .unwrap_or_default();
    assert!(m.contains("line 2") && m.contains("utf-7"), "{m}");
}
