//! Hostile and broken predicates: each must end with the right outcome and a clear
//! message, the host must carry on, and the next predicate must still answer correctly.

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use stpr_runtime::{
    Limits, Outcome, PointError, Predicate, Rejected, Sandbox, SandboxOptions, Verdict,
};

fn options(limits: Limits) -> SandboxOptions {
    SandboxOptions {
        limits,
        cache_dir: Some(std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache")),
    }
}

fn test_limits() -> Limits {
    Limits {
        fuel_per_point: 20_000_000,
        memory_bytes: 96 << 20,
        deadline: Duration::from_secs(20),
        max_traps_per_batch: 8,
        ..Limits::default()
    }
}

fn sandbox() -> &'static Sandbox {
    static SB: OnceLock<Sandbox> = OnceLock::new();
    SB.get_or_init(|| Sandbox::with_options(options(test_limits())).expect("sandbox"))
}

const GOOD: &str = r#"
import math

def is_in_constraints_disk(x, y, z):
    return math.sqrt(x * x + y * y) < 1.0

def get_bounding_box_disk():
    return (-1, 1, -1, 1, -0.5, 0.5)
"#;

/// The canary run after each hostile case: a correct predicate must still be correct.
fn assert_good_still_works() {
    let mut p = sandbox().load(GOOD, None).expect("good predicate loads");
    let e = p.evaluate(&[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.5, 0.5, 0.0]]);
    assert_eq!(
        e.verdicts,
        vec![Verdict::Forbidden, Verdict::Allowed, Verdict::Forbidden]
    );
    assert_eq!(e.outcome, Outcome::Ok);
}

fn load(src: &str) -> Predicate {
    match sandbox().load(src, None) {
        Ok(p) => p,
        Err(r) => panic!("expected to load, got {r}"),
    }
}

fn reject(src: &str) -> Rejected {
    match sandbox().load(src, None) {
        Ok(p) => panic!("expected a rejection, loaded {:?}", p.info()),
        Err(r) => r,
    }
}

fn one(src: &str) -> (Verdict, Option<String>, Predicate) {
    let mut p = load(src);
    let e = p.evaluate(&[[0.25, 0.5, 0.0]]);
    (e.verdicts[0], e.message, p)
}

fn msg(m: &Option<String>) -> &str {
    m.as_deref().unwrap_or("")
}

#[test]
fn good_predicate_and_its_bounding_box() {
    let p = load(GOOD);
    assert_eq!(p.info().function, "is_in_constraints_disk");
    assert_eq!(p.info().bbox, Some([-1.0, 1.0, -1.0, 1.0, -0.5, 0.5]));
    assert_good_still_works();
}

#[test]
fn only_a_real_bool_is_an_answer() {
    for (ret, shown) in [
        ("1", "int 1"),
        ("0", "int 0"),
        ("None", "NoneType None"),
        ("'yes'", "str 'yes'"),
        ("float('nan')", "float nan"),
        ("[True]", "list"),
        ("x > 0 and 1", "int 1"),
    ] {
        let src = format!("def is_in_constraints_o(x, y, z):\n    return {ret}\n");
        let (v, m, _) = one(&src);
        assert_eq!(v, Verdict::Error(PointError::NotBool), "return {ret}");
        assert!(
            msg(&m).contains(shown) && msg(&m).contains("not bool"),
            "{ret}: {m:?}"
        );
    }
    // A subclass of bool cannot exist, but an object with __bool__ is still not a bool.
    let (v, _, _) = one(
        "class T:\n    def __bool__(self):\n        return True\n\ndef is_in_constraints_o(x, y, z):\n    return T()\n",
    );
    assert_eq!(v, Verdict::Error(PointError::NotBool));
    assert_good_still_works();
}

#[test]
fn an_exception_costs_only_its_point() {
    let mut p = load("def is_in_constraints_o(x, y, z):\n    if x < 0:\n        raise ValueError('negative x')\n    return x > 1\n");
    let e = p.evaluate(&[[2.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]);
    assert_eq!(
        e.verdicts,
        vec![
            Verdict::Forbidden,
            Verdict::Error(PointError::Raised),
            Verdict::Allowed
        ]
    );
    assert_eq!(e.outcome, Outcome::Ok, "an exception is not a limit");
    let m = msg(&e.message);
    assert!(
        m.starts_with("point 1 ") && m.contains("ValueError: negative x"),
        "{m}"
    );
    let a = p.audit();
    assert_eq!((a.points, a.forbidden, a.allowed, a.errors), (3, 1, 1, 1));
}

#[test]
fn imports_are_refused_by_every_route() {
    // Statement at module level: the load is rejected, naming what is allowed.
    let r = reject("import os\ndef is_in_constraints_o(x, y, z):\n    return False\n");
    assert_eq!(r.audit.outcome, Outcome::LoadError);
    let m = msg(&r.audit.message);
    assert!(
        m.contains("import of 'os' is not allowed") && m.contains("allowed modules: math"),
        "{m}"
    );

    for route in [
        "import socket",
        "from subprocess import run",
        "__import__('os')",
        "import importlib; importlib.import_module('os')",
        "import sys",
        "import time",
        "import re",
        "import random",
        "from . import secrets",
        "__builtins__.__import__('os') if hasattr(__builtins__, '__import__') else __builtins__['__import__']('os')",
        "exec('import os')",
        "eval(\"__import__('posix')\")",
        "exec(compile('import ctypes', '<x>', 'exec'))",
        "(lambda: 0).__globals__['__builtins__'].__import__('os')",
    ] {
        let src = format!("def is_in_constraints_o(x, y, z):\n    {route}\n    return False\n");
        let (v, m, _) = one(&src);
        assert_eq!(v, Verdict::Error(PointError::Raised), "{route}");
        assert!(msg(&m).contains("ImportError") && msg(&m).contains("not allowed"), "{route}: {m:?}");
    }
    // The allowed module still imports, by statement and by from-import.
    let (v, _, _) = one("from math import hypot\nimport math\ndef is_in_constraints_o(x, y, z):\n    return hypot(3, 4) == 5.0 and math.pi > 3\n");
    assert_eq!(v, Verdict::Forbidden);
    assert_good_still_works();
}

/// Introspection can dig up the interpreter's own `sys` (through the frozen import
/// machinery's globals). What it finds must be harmless: no OS, socket or file module
/// exists in the guest at all, and the clock and sleep are the host's stubs.
const DIG_UP_SYS: &str = r#"
def dig():
    for c in ().__class__.__base__.__subclasses__():
        g = getattr(getattr(c, '__init__', None), '__globals__', None)
        if g and 'sys' in g and '_imp' in g:
            return g['sys'], g['_imp']
    raise LookupError('no route to sys')
"#;

#[test]
fn builtins_recovered_by_introspection_reach_nothing() {
    let src = format!(
        "{DIG_UP_SYS}\nsys, _imp = dig()\nnames = set(sys.builtin_module_names)\n\
         danger = names & {{'os', 'posix', 'nt', 'socket', '_socket', 'select', 'mmap', 'fcntl', '_posixsubprocess', 'signal', '_signal', 'ctypes', '_ctypes', 'resource', 'pwd'}}\n\
         def is_in_constraints_o(x, y, z):\n    if danger:\n        raise RuntimeError('dangerous modules: %s' % sorted(danger))\n    return True\n"
    );
    let (v, m, _) = one(&src);
    assert_eq!(v, Verdict::Forbidden, "{m:?}");

    // `time` can be created behind the gate's back; its clock is frozen and sleep is free.
    let src = format!(
        "{DIG_UP_SYS}\nsys, _imp = dig()\nclass Spec:\n    name = 'time'\n\
         time = _imp.create_builtin(Spec())\n\
         def is_in_constraints_o(x, y, z):\n    t0 = time.time()\n    time.sleep(10**6)\n    time.sleep(3600)\n    return t0 == time.time() == 1767225600.0 and time.monotonic() == time.monotonic()\n"
    );
    let started = Instant::now();
    let (v, m, _) = one(&src);
    assert_eq!(v, Verdict::Forbidden, "{m:?}");
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "a sleep reached the host"
    );
    assert_good_still_works();
}

#[test]
fn no_file_access() {
    let (v, m, _) = one(
        "def is_in_constraints_o(x, y, z):\n    open('/etc/passwd').read()\n    return False\n",
    );
    assert_eq!(v, Verdict::Error(PointError::Raised));
    assert!(
        msg(&m).contains("PermissionError") && msg(&m).contains("no file access"),
        "{m:?}"
    );
    // The real file classes, found by introspection, hit the host's stubs.
    let src = format!(
        "{DIG_UP_SYS}\nsys, _imp = dig()\nio = sys.modules['_io']\n\
         def is_in_constraints_o(x, y, z):\n    io.FileIO('/etc/passwd', 'r').read()\n    return False\n"
    );
    let (v, m, _) = one(&src);
    assert_eq!(v, Verdict::Error(PointError::Raised), "{m:?}");
    assert!(msg(&m).contains("Error"), "{m:?}");
    assert!(!msg(&m).contains("root:"), "file contents leaked: {m:?}");
    assert_good_still_works();
}

#[test]
fn infinite_loops_stop_on_fuel_and_the_batch_goes_on() {
    for body in [
        "while True:\n            pass",
        "while True:\n            try:\n                raise KeyboardInterrupt\n            except BaseException:\n                pass",
        "n = 0\n        while True:\n            try:\n                n += 1\n                [][1]\n            except:\n                continue",
    ] {
        let src = format!("def is_in_constraints_o(x, y, z):\n    if x > 0:\n        {body}\n    return y > 0\n");
        let mut p = load(&src);
        let e = p.evaluate(&[[-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [-1.0, 1.0, 0.0]]);
        assert_eq!(
            e.verdicts,
            vec![
                Verdict::Forbidden,
                Verdict::Error(PointError::OutOfFuel),
                Verdict::Allowed,
                Verdict::Forbidden
            ],
            "{body}"
        );
        assert_eq!(e.outcome, Outcome::OutOfFuel);
        assert!(msg(&e.message).contains("point 1") && msg(&e.message).contains("fuel"), "{:?}", e.message);
        let a = p.audit();
        assert_eq!(a.instances, 2, "a trapped instance is replaced, once");
        assert!(a.fuel.max >= 20_000_000, "the runaway point is billed its budget");
    }
    // At module level it is a rejected load.
    let r = reject("while True:\n    pass\ndef is_in_constraints_o(x, y, z):\n    return False\n");
    assert_eq!(r.audit.outcome, Outcome::OutOfFuel);
    assert_good_still_works();
}

#[test]
fn memory_bombs_hit_the_memory_limit() {
    // Enough fuel to reach the memory cap: filling memory costs fuel too.
    let sb = Sandbox::with_options(options(Limits {
        fuel_per_point: 4_000_000_000,
        ..test_limits()
    }))
    .unwrap();
    let one = |src: &str| {
        let mut p = sb.load(src, None).unwrap();
        let e = p.evaluate(&[[0.25, 0.5, 0.0]]);
        assert_eq!(e.outcome, Outcome::MemoryLimit, "{:?}", e.message);
        (e.verdicts[0], e.message, p)
    };
    // One huge allocation: RustPython raises MemoryError; the verdict says which limit.
    for bomb in ["'a' * (10 ** 9)", "bytearray(10 ** 9)", "[0] * (10 ** 8)"] {
        let (v, m, p) = one(&format!(
            "def is_in_constraints_o(x, y, z):\n    s = {bomb}\n    return False\n"
        ));
        assert_eq!(v, Verdict::Error(PointError::MemoryLimit), "{bomb}: {m:?}");
        assert!(msg(&m).contains("96 MiB memory limit"), "{m:?}");
        assert!(p.audit().peak_memory_bytes <= 96 << 20);
    }
    // Many small allocations grow until the cap.
    let (v, m, p) = one("def is_in_constraints_o(x, y, z):\n    l = []\n    while True:\n        l.append(bytearray(1 << 20))\n");
    assert_eq!(v, Verdict::Error(PointError::MemoryLimit), "{m:?}");
    assert!(msg(&m).contains("memory limit"), "{m:?}");
    let a = p.audit();
    assert!(
        a.peak_memory_bytes <= 96 << 20,
        "peak {}",
        a.peak_memory_bytes
    );
    assert_good_still_works();
}

#[test]
fn huge_integers_run_out_of_fuel_or_memory() {
    let (v, m, _) =
        one("def is_in_constraints_o(x, y, z):\n    n = 10 ** (10 ** 9)\n    return n > 0\n");
    assert!(
        matches!(
            v,
            Verdict::Error(PointError::OutOfFuel)
                | Verdict::Error(PointError::MemoryLimit)
                | Verdict::Error(PointError::Raised)
        ),
        "{v:?} {m:?}"
    );
    assert_good_still_works();
}

#[test]
fn deep_recursion_and_a_raised_recursion_limit() {
    let (v, m, _) = one(
        "def f(n):\n    return f(n + 1)\n\ndef is_in_constraints_o(x, y, z):\n    return f(0)\n",
    );
    assert_eq!(v, Verdict::Error(PointError::Raised));
    let m = msg(&m);
    assert!(m.contains("RecursionError"), "{m}");
    assert!(
        m.len() <= 4200,
        "traceback not truncated: {} bytes",
        m.len()
    );

    let src = format!(
        "{DIG_UP_SYS}\nsys, _imp = dig()\nsys.setrecursionlimit(10 ** 7)\n\
         def f(n):\n    return f(n + 1) + 1\n\ndef is_in_constraints_o(x, y, z):\n    return f(0) > 0\n"
    );
    let (v, m, _) = one(&src);
    assert!(
        matches!(
            v,
            Verdict::Error(
                PointError::StackOverflow
                    | PointError::OutOfFuel
                    | PointError::Trap
                    | PointError::Raised
            )
        ),
        "{v:?} {m:?}"
    );
    assert_good_still_works();
}

#[test]
fn output_floods_are_capped() {
    let mut p = load("def is_in_constraints_o(x, y, z):\n    for i in range(2000):\n        print('x' * 100)\n    return False\n");
    let e = p.evaluate(&[[0.0, 0.0, 0.0]]);
    assert_eq!(e.verdicts, vec![Verdict::Allowed]);
    let out = p.output();
    assert!(
        out.len() <= 64 << 10 && out.len() > 60_000,
        "kept {} bytes",
        out.len()
    );
    assert!(out.starts_with("xxxx"));
    assert_good_still_works();
}

#[test]
fn syntax_errors_and_missing_or_extra_functions() {
    let r = reject("def is_in_constraints_o(x, y, z)\n    return False\n");
    assert_eq!(r.audit.outcome, Outcome::LoadError);
    let m = msg(&r.audit.message);
    assert!(m.contains("SyntaxError") && m.contains("line 1"), "{m}");

    let r = reject("def is_in_constraint_o(x, y, z):\n    return False\n");
    assert!(
        msg(&r.audit.message).contains("no function named is_in_constraints_<object>"),
        "{:?}",
        r.audit.message
    );

    let two = "def is_in_constraints_a(x, y, z):\n    return False\ndef is_in_constraints_b(x, y, z):\n    return True\n";
    let r = reject(two);
    assert!(
        msg(&r.audit.message).contains("several")
            && msg(&r.audit.message).contains("is_in_constraints_a, is_in_constraints_b")
    );
    // Naming the object picks one; naming a missing one says what exists.
    let mut p = sandbox().load(two, Some("b")).unwrap();
    assert_eq!(p.evaluate(&[[0.0; 3]]).verdicts, vec![Verdict::Forbidden]);
    let r = sandbox().load(two, Some("c")).err().unwrap();
    assert!(
        msg(&r.audit.message).contains("is_in_constraints_c")
            && msg(&r.audit.message).contains("found: is_in_constraints_a")
    );

    let r = reject("raise SystemExit(3)\ndef is_in_constraints_o(x, y, z):\n    return False\n");
    assert_eq!(r.audit.outcome, Outcome::LoadError);
    assert!(msg(&r.audit.message).contains("SystemExit"));
    assert_good_still_works();
}

#[test]
fn wrong_signature_is_an_error_per_point() {
    let (v, m, _) = one("def is_in_constraints_o(x, y):\n    return False\n");
    assert_eq!(v, Verdict::Error(PointError::Raised));
    assert!(msg(&m).contains("TypeError"), "{m:?}");
}

#[test]
fn bad_bounding_boxes_are_reported() {
    for (ret, expect) in [
        ("(0, 1, 0, 1, 0)", "6 numbers"),
        ("(1, 0, 0, 1, 0, 1)", "xmin = 1 is above xmax = 0"),
        ("(0, 1, 0, float('inf'), 0, 1)", "ymax must be a finite"),
        ("(0, 1, 0, True, 0, 1)", "ymax must be a finite"),
        ("'box'", "must be a tuple"),
        ("1 / 0", "ZeroDivisionError"),
    ] {
        let src = format!(
            "def is_in_constraints_o(x, y, z):\n    return False\ndef get_bounding_box_o():\n    return {ret}\n"
        );
        let p = load(&src);
        assert_eq!(p.info().bbox, None);
        let err = p.info().bbox_error.clone().unwrap_or_default();
        assert!(err.contains(expect), "{ret}: {err}");
    }
}

#[test]
fn state_does_not_leak_between_predicates() {
    let mut evil = load(
        "import math\nmath.sqrt = lambda v: 0.0\nb = __builtins__ if isinstance(__builtins__, dict) else __builtins__.__dict__\nb['abs'] = lambda v: 0\n\
         def is_in_constraints_o(x, y, z):\n    return math.sqrt(4.0) == 0.0 and abs(-3) == 0\n",
    );
    assert_eq!(
        evil.evaluate(&[[0.0; 3]]).verdicts,
        vec![Verdict::Forbidden]
    );
    let mut p = load("import math\ndef is_in_constraints_o(x, y, z):\n    return math.sqrt(4.0) == 2.0 and abs(-3) == 3\n");
    assert_eq!(p.evaluate(&[[0.0; 3]]).verdicts, vec![Verdict::Forbidden]);
    assert_good_still_works();
}

#[test]
fn a_deadline_stops_a_slow_batch() {
    let sb = Sandbox::with_options(options(Limits {
        fuel_per_point: 2_000_000_000,
        fuel_per_batch: u64::MAX / 2,
        deadline: Duration::from_millis(300),
        ..test_limits()
    }))
    .unwrap();
    let mut p = sb
        .load("def is_in_constraints_o(x, y, z):\n    n = 0\n    for i in range(300000):\n        n += i\n    return n < 0\n", None)
        .unwrap();
    let started = Instant::now();
    let e = p.evaluate(&[[0.0; 3]; 50]);
    assert!(
        started.elapsed() < Duration::from_secs(3),
        "took {:?}",
        started.elapsed()
    );
    assert_eq!(e.outcome, Outcome::Deadline);
    assert!(e.verdicts.contains(&Verdict::Error(PointError::Deadline)));
    assert!(!e.verdicts.contains(&Verdict::Forbidden));
    assert!(msg(&e.message).contains("deadline"));
}

#[test]
fn the_batch_fuel_budget_stops_the_rest() {
    let sb = Sandbox::with_options(options(Limits {
        fuel_per_batch: 2_000_000,
        ..test_limits()
    }))
    .unwrap();
    let mut p = sb.load(GOOD, None).unwrap();
    let e = p.evaluate(&vec![[0.0; 3]; 1000]);
    assert_eq!(e.outcome, Outcome::OutOfFuel);
    let done = e.count(|v| *v == Verdict::Forbidden);
    let not_run = e.count(|v| *v == Verdict::Error(PointError::NotRun));
    assert!(done > 10 && done < 1000, "{done} points ran");
    assert_eq!(done + not_run + 1, 1000);
    assert!(e.fuel.iter().sum::<u64>() <= 2_000_000);
}

#[test]
fn repeated_traps_give_up_the_batch() {
    let mut p = load("def is_in_constraints_o(x, y, z):\n    while True:\n        pass\n");
    let e = p.evaluate(&vec![[0.0; 3]; 100]);
    assert_eq!(e.count(|v| *v == Verdict::Error(PointError::OutOfFuel)), 8);
    assert_eq!(e.count(|v| *v == Verdict::Error(PointError::NotRun)), 92);
    assert!(
        msg(&e.message).contains("gave up after 8 traps"),
        "{:?}",
        e.message
    );
}

#[test]
fn same_point_same_answer_on_fresh_instances() {
    // hash() of a string is seeded: a fixed seed makes it the same on every instance.
    let src = "def is_in_constraints_o(x, y, z):\n    return hash('stpr' + str(x)) % 2 == 0\n";
    let pts: Vec<[f64; 3]> = (0..50).map(|i| [i as f64, 0.0, 0.0]).collect();
    let a = load(src).evaluate(&pts).verdicts;
    let b = load(src).evaluate(&pts).verdicts;
    assert_eq!(a, b);
    assert!(a.contains(&Verdict::Forbidden) && a.contains(&Verdict::Allowed));
}

#[test]
fn the_artifact_cache_refuses_a_corrupt_file() {
    let dir = tempfile::tempdir().unwrap();
    let opts = SandboxOptions {
        limits: test_limits(),
        cache_dir: Some(dir.path().to_path_buf()),
    };
    let first = Sandbox::with_options(opts.clone()).unwrap();
    assert_eq!(first.origin(), &stpr_runtime::ModuleOrigin::Compiled);
    let second = Sandbox::with_options(opts.clone()).unwrap();
    let stpr_runtime::ModuleOrigin::Cached(path) = second.origin().clone() else {
        panic!("second sandbox did not use the cache");
    };
    // Flip one byte in the middle of the artifact: it must be recompiled, not loaded.
    let mut bytes = std::fs::read(&path).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let third = Sandbox::with_options(opts).unwrap();
    assert_eq!(third.origin(), &stpr_runtime::ModuleOrigin::Compiled);
    let mut p = third.load(GOOD, None).unwrap();
    assert_eq!(p.evaluate(&[[0.0; 3]]).verdicts, vec![Verdict::Forbidden]);
}
