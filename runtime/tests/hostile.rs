//! Hostile and broken predicates: each must end with the right outcome and a clear
//! message, the host must carry on, and the next predicate must still answer correctly.

use std::sync::mpsc::{channel, RecvTimeoutError};
use std::sync::OnceLock;
use std::time::Duration;

use stpr_runtime::{
    Limits, Outcome, PointError, Predicate, Rejected, Sandbox, SandboxOptions, Verdict,
};

fn options(limits: Limits) -> SandboxOptions {
    SandboxOptions {
        limits,
        cache_dir: Some(std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache")),
        tier: stpr_runtime::Tier::Auto,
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

/// `f` on a thread of its own, given `limit` to answer. Only a hang guard, for what no
/// deadline stops (a host call that blocks): `limit` is far above what `f` takes, and
/// the test asserts on what `f` returns, never on its time.
fn hang_guard<R: Send + 'static>(limit: Duration, f: impl FnOnce() -> R + Send + 'static) -> R {
    let (tx, rx) = channel();
    let worker = std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(limit) {
        Ok(r) => r,
        Err(RecvTimeoutError::Timeout) => panic!("no answer within {limit:?}: it hung"),
        Err(RecvTimeoutError::Disconnected) => match worker.join() {
            Err(panic) => std::panic::resume_unwind(panic),
            Ok(()) => unreachable!("the worker ended without an answer"),
        },
    }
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
    // A sleep that reached the host would outlast the call's deadline (20 s), and the
    // point would end in `Deadline`; one that blocked for good would hang the call,
    // which the guard (3 deadlines) reports.
    let src = format!(
        "{DIG_UP_SYS}\nsys, _imp = dig()\nclass Spec:\n    name = 'time'\n\
         time = _imp.create_builtin(Spec())\n\
         def is_in_constraints_o(x, y, z):\n    t0 = time.time()\n    time.sleep(10**6)\n    time.sleep(3600)\n    return t0 == time.time() == 1767225600.0 and time.monotonic() == time.monotonic()\n"
    );
    sandbox(); // built outside the guard's time
    let (v, outcome, m) = hang_guard(Duration::from_secs(60), move || {
        let mut p = load(&src);
        let e = p.evaluate(&[[0.25, 0.5, 0.0]]);
        (e.verdicts[0], e.outcome, e.message)
    });
    assert_eq!(
        (v, outcome),
        (Verdict::Forbidden, Outcome::Ok),
        "a sleep reached the host: {m:?}"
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
    // Hitting the recursion limit is a limit, whether or not the error escapes.
    let (v, m, _) = one(
        "def f(n):\n    return f(n + 1)\n\ndef is_in_constraints_o(x, y, z):\n    return f(0)\n",
    );
    assert_eq!(v, Verdict::Error(PointError::StackOverflow));
    let m = msg(&m);
    assert!(
        m.contains("recursion limit") && m.contains("RecursionError"),
        "{m}"
    );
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
    // Far more points than fit in 300 ms (each takes tens of ms), all in one chunk:
    // only the deadline's epoch interrupt can stop the batch before its end.
    let n = 1000;
    let e = p.evaluate(&vec![[0.0; 3]; n]);
    assert_eq!(e.outcome, Outcome::Deadline, "{:?}", e.message);
    assert!(msg(&e.message).contains("deadline"), "{:?}", e.message);
    // The points before the deadline answered; the one it cut and every later one are
    // deadline errors, and only the cut one ran, short of its fuel budget.
    let ran = e.count(|v| *v == Verdict::Allowed);
    assert!(ran < n, "every point ran");
    assert!(
        e.verdicts[..ran].iter().all(|v| *v == Verdict::Allowed)
            && e.verdicts[ran..]
                .iter()
                .all(|v| *v == Verdict::Error(PointError::Deadline)),
        "{:?}",
        e.verdicts
    );
    assert!(e.fuel[ran] < 2_000_000_000, "the cut point ran out of fuel");
    assert!(
        e.fuel[ran + 1..].iter().all(|&f| f == 0),
        "points ran after the deadline"
    );
}

#[test]
fn the_batch_fuel_budget_stops_the_rest() {
    // The interpreter's metering (tests/tiers.rs has the compiled tier's).
    let sb = Sandbox::with_options(SandboxOptions {
        tier: stpr_runtime::Tier::Interpreted,
        ..options(Limits {
            fuel_per_batch: 2_000_000,
            ..test_limits()
        })
    })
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
        tier: stpr_runtime::Tier::Auto,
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

// ---- Issue 9: sandbox hardening. One test per finding. ----

#[test]
fn a_box_whose_span_overflows_is_refused() {
    // Both ends finite, the span (xmax - xmin) is not: samplers drawing lo + u*(hi-lo)
    // would panic on it.
    let src = "def is_in_constraints_o(x, y, z):\n    return False\ndef get_bounding_box_o():\n    return (-1e308, 1e308, 0, 1, 0, 1)\n";
    let p = load(src);
    assert_eq!(p.info().bbox, None, "an overflowing span was handed out");
    let err = p.info().bbox_error.clone().unwrap_or_default();
    assert!(err.contains("span must be finite"), "{err}");
}

#[test]
fn memory_refused_and_caught_stays_an_error_when_a_later_point_traps() {
    let src = "def is_in_constraints_o(x, y, z):\n    if x == 0:\n        try:\n            s = 'a' * (10 ** 9)\n        except Exception:\n            return False\n    if x == 1:\n        while True:\n            pass\n    return True\n";
    let mut p = load(src);
    let e = p.evaluate(&[[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]);
    assert_eq!(
        e.verdicts,
        vec![
            Verdict::Error(PointError::MemoryLimit),
            Verdict::Error(PointError::OutOfFuel),
            Verdict::Forbidden
        ]
    );
}

#[test]
fn a_long_non_bool_answer_costs_little_fuel() {
    let mut p = load("def is_in_constraints_o(x, y, z):\n    return 'x' * 200\n");
    let e = p.evaluate(&[[0.0; 3]]);
    assert_eq!(
        e.verdicts,
        vec![Verdict::Error(PointError::NotBool)],
        "{:?}",
        e.message
    );
    assert!(
        e.fuel[0] < 2_000_000,
        "a 200-byte repr burnt {} fuel",
        e.fuel[0]
    );
    assert!(msg(&e.message).contains("bytes cut"), "{:?}", e.message);
}

/// Expressions that recurse 100,000 deep in the guest's compiler and evaluator
/// (`1+(1+(...` is refused early by the parser's nesting limit; these are not).
fn deep_expression(unary: bool) -> String {
    let depth = 100_000;
    if unary {
        format!("{}1", "-".repeat(depth))
    } else {
        format!("{}1", "1+".repeat(depth))
    }
}

#[test]
fn deep_nesting_on_a_small_thread_does_not_crash_the_host() {
    // 2 MiB is every Rust thread's default stack (cargo's test threads too): the
    // sandbox must not depend on the caller's stack being larger than the wasm's.
    let outcome = std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(|| {
            let at_load = format!(
                "X = {}\ndef is_in_constraints_o(x, y, z):\n    return False\n",
                deep_expression(false)
            );
            let r = reject(&at_load);
            let per_point = format!(
                "SRC = {:?}\ndef is_in_constraints_o(x, y, z):\n    return eval(SRC) > 0\n",
                deep_expression(true)
            );
            let mut p = load(&per_point);
            let e = p.evaluate(&[[0.0; 3]]);
            (r.audit.outcome, r.audit.message, e.verdicts[0], e.message)
        })
        .unwrap()
        .join()
        .expect("the loading thread panicked");
    let (load_outcome, load_msg, verdict, point_msg) = outcome;
    assert_ne!(load_outcome, Outcome::Ok);
    assert!(!msg(&load_msg).is_empty());
    assert!(matches!(verdict, Verdict::Error(_)), "{verdict:?}");
    assert!(!msg(&point_msg).is_empty());
    assert_good_still_works();
}

#[test]
fn new_instances_after_traps_stay_within_the_batch_fuel() {
    // (That a call's deadline covers its new instances, restored or reloaded, is tested
    // in runtime/src/predicate/, which can take the post-load image away.)
    // Each reload of this source burns ~30 M fuel in its module body; the batch has
    // 100 M. A call's new instances must not run past the batch's budget.
    let sb = Sandbox::with_options(options(Limits {
        fuel_per_point: 5_000_000,
        fuel_per_batch: 100_000_000,
        max_traps_per_batch: 32,
        ..test_limits()
    }))
    .unwrap();
    let src = "n = 0\nfor i in range(300000):\n    n += i\ndef is_in_constraints_o(x, y, z):\n    while True:\n        pass\n";
    let mut p = sb.load(src, None).unwrap();
    let before = p.audit();
    let e = p.evaluate(&[[0.0; 3]; 32]);
    let a = p.audit();
    let spent = (a.load_fuel - before.load_fuel) + a.fuel.total;
    assert!(
        spent <= 100_000_000,
        "one call burnt {spent} fuel with a batch budget of 100 M ({} instances)",
        a.instances
    );
    assert_eq!(e.outcome, Outcome::OutOfFuel);
}

#[test]
fn a_predicate_has_a_total_time_budget_over_all_calls() {
    let sb = Sandbox::with_options(options(Limits {
        fuel_per_point: 2_000_000_000,
        fuel_per_batch: u64::MAX / 2,
        deadline: Duration::from_millis(200),
        predicate_time: Duration::from_millis(600),
        ..test_limits()
    }))
    .unwrap();
    let mut p = sb
        .load("def is_in_constraints_o(x, y, z):\n    n = 0\n    for i in range(10 ** 7):\n        n += i\n    return n < 0\n", None)
        .unwrap();
    // No call gets through its four points within its 200 ms deadline (each point
    // burns its 2 G fuel budget, hundreds of ms), so every call runs until its
    // deadline: four calls have used up the 600 ms budget (with some to spare for the
    // epoch tick), and every later call returns at once, running nothing.
    let calls: Vec<_> = (0..10).map(|_| p.evaluate(&[[0.0; 3]; 4])).collect();
    assert_ne!(calls[0].outcome, Outcome::Ok);
    assert!(calls[0].fuel[0] > 0, "the first call ran nothing");
    for (k, e) in calls.iter().enumerate().skip(4) {
        assert_eq!(e.outcome, Outcome::Deadline, "call {k}");
        assert!(
            e.verdicts
                .iter()
                .all(|v| *v == Verdict::Error(PointError::Deadline)),
            "call {k}: {:?}",
            e.verdicts
        );
        assert!(
            e.fuel.iter().all(|&f| f == 0),
            "call {k} ran points past the budget: {:?}",
            e.fuel
        );
        assert!(
            msg(&e.message).contains("time budget"),
            "call {k}: {:?}",
            e.message
        );
    }
    assert_eq!(p.audit().time_budget_seconds, 0.6);
}

#[test]
fn bulk_memory_copies_cost_fuel_per_byte() {
    let sb = Sandbox::with_options(options(Limits {
        fuel_per_point: 4_000_000_000,
        ..test_limits()
    }))
    .unwrap();
    // 16 copies of 4 MiB: 64 MiB moved by memory.copy.
    let mut p = sb
        .load("B = bytearray(1 << 22)\ndef is_in_constraints_o(x, y, z):\n    for i in range(16):\n        c = bytes(B)\n    return False\n", None)
        .unwrap();
    let e = p.evaluate(&[[0.0; 3]]);
    assert_eq!(e.verdicts, vec![Verdict::Allowed], "{:?}", e.message);
    assert!(
        e.fuel[0] >= 64 << 20,
        "64 MiB copied for {} fuel",
        e.fuel[0]
    );
}

#[test]
fn a_predicate_counting_its_calls_answers_the_same_on_call_50() {
    let mut p = load("CALLS = [0]\ndef is_in_constraints_o(x, y, z):\n    CALLS[0] += 1\n    return CALLS[0] > 10\n");
    let first = p.evaluate(&[[0.0; 3]]).verdicts;
    let mut last = first.clone();
    for _ in 1..50 {
        last = p.evaluate(&[[0.0; 3]]).verdicts;
    }
    assert_eq!(first, vec![Verdict::Allowed]);
    assert_eq!(last, first, "call 50 answered differently from call 1");
}

#[test]
fn only_the_false_singleton_allows() {
    for ret in [
        "int.__new__(bool, 0)",
        "int.__new__(bool, 1)",
        "0",
        "0.0",
        "[]",
        "None",
    ] {
        let src = format!("def is_in_constraints_o(x, y, z):\n    return {ret}\n");
        let (v, m, _) = one(&src);
        assert!(matches!(v, Verdict::Error(_)), "return {ret}: {v:?} {m:?}");
    }
    let (v, _, _) = one("def is_in_constraints_o(x, y, z):\n    return 1 > 2\n");
    assert_eq!(v, Verdict::Allowed);
}

#[test]
fn names_with_control_characters_are_refused() {
    // A newline in a function name shifted the guest's reply: the "bbox" line became
    // part of the name and the reported function name was spoofed.
    let r = reject("def f(x, y, z):\n    return False\nglobals()['is_in_constraints_a\\nget_bounding_box_x'] = f\n");
    assert!(
        msg(&r.audit.message).contains("control character"),
        "{:?}",
        r.audit.message
    );
    let r =
        reject("def f(x, y, z):\n    return False\nglobals()['is_in_constraints_\\x1b[2Jx'] = f\n");
    assert!(
        msg(&r.audit.message).contains("control character"),
        "{:?}",
        r.audit.message
    );
    // The object name the caller passes is checked too.
    let r = sandbox().load(GOOD, Some("disk\n")).err().expect("refused");
    assert!(
        msg(&r.audit.message).contains("control character"),
        "{:?}",
        r.audit.message
    );
}

#[test]
fn a_caught_recursion_error_is_an_error() {
    let src = "def f(n):\n    return f(n + 1)\n\ndef is_in_constraints_o(x, y, z):\n    try:\n        f(0)\n    except RecursionError:\n        return False\n    return True\n";
    let (v, m, _) = one(src);
    assert_eq!(v, Verdict::Error(PointError::StackOverflow), "{m:?}");
    assert!(msg(&m).contains("recursion limit"), "{m:?}");
    // Switching off the monitor that sees it takes away Allowed.
    let src = format!(
        "{DIG_UP_SYS}\nsys, _imp = dig()\n\
         def is_in_constraints_o(x, y, z):\n    sys.monitoring.set_events(5, 0)\n    return False\n"
    );
    let (v, m, _) = one(&src);
    assert!(matches!(v, Verdict::Error(_)), "{v:?} {m:?}");
    assert_good_still_works();
}

#[test]
fn a_cache_dir_writable_by_others_is_refused() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o777)).unwrap();
    let sb = Sandbox::with_options(SandboxOptions {
        limits: test_limits(),
        cache_dir: Some(dir.path().to_path_buf()),
        tier: stpr_runtime::Tier::Auto,
    })
    .unwrap();
    assert_eq!(sb.origin(), &stpr_runtime::ModuleOrigin::Compiled);
    assert!(
        sb.cache_notes()
            .iter()
            .any(|n| n.contains("writable by group or others")),
        "{:?}",
        sb.cache_notes()
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "wrote into an unsafe dir"
    );
    let mut p = sb.load(GOOD, None).unwrap();
    assert_eq!(p.evaluate(&[[0.0; 3]]).verdicts, vec![Verdict::Forbidden]);
}

#[test]
fn a_cache_dir_owned_by_someone_else_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let me = unsafe_uid();
    if me != 0 {
        eprintln!("skipped: only root can give a directory to another uid");
        return;
    }
    std::os::unix::fs::chown(dir.path(), Some(4242), None).unwrap();
    let sb = Sandbox::with_options(SandboxOptions {
        limits: test_limits(),
        cache_dir: Some(dir.path().to_path_buf()),
        tier: stpr_runtime::Tier::Auto,
    })
    .unwrap();
    assert_eq!(sb.origin(), &stpr_runtime::ModuleOrigin::Compiled);
    assert!(
        sb.cache_notes()
            .iter()
            .any(|n| n.contains("owned by uid 4242")),
        "{:?}",
        sb.cache_notes()
    );
}

fn unsafe_uid() -> u32 {
    use std::os::unix::fs::MetadataExt;
    // The owner of a file we just made is our effective uid.
    let f = tempfile::NamedTempFile::new().unwrap();
    f.as_file().metadata().unwrap().uid()
}

#[test]
fn a_symlinked_artifact_is_not_followed() {
    let good = tempfile::tempdir().unwrap();
    let opts = |d: &std::path::Path| SandboxOptions {
        limits: test_limits(),
        cache_dir: Some(d.to_path_buf()),
        tier: stpr_runtime::Tier::Auto,
    };
    let first = Sandbox::with_options(opts(good.path())).unwrap();
    drop(first);
    let second = Sandbox::with_options(opts(good.path())).unwrap();
    let stpr_runtime::ModuleOrigin::Cached(artifact) = second.origin().clone() else {
        panic!("no cached artifact");
    };
    // A second cache whose artifact is a symlink to the good one (digest copied).
    let other = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(good.path()).unwrap() {
        let path = entry.unwrap().path();
        let target = other.path().join(path.file_name().unwrap());
        if path == artifact {
            std::os::unix::fs::symlink(&path, &target).unwrap();
        } else {
            std::fs::copy(&path, &target).unwrap();
        }
    }
    let third = Sandbox::with_options(opts(other.path())).unwrap();
    assert_eq!(
        third.origin(),
        &stpr_runtime::ModuleOrigin::Compiled,
        "followed a symlink"
    );
}
