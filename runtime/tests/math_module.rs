//! The interpreted tier's `math` module against CPython 3.11, the oracle (python3 must
//! be on the machine). For each function one predicate source holds a table of
//! argument tuples (edge values and random ones) and `run(i)`, which calls the function
//! on case i and encodes what came back: a float by `float.hex` (so -0.0, NaN and every
//! bit count), an int by `hex`, tuples item by item, an exception as its type name and
//! message. python3 runs that source and prints the table of its answers; the sandbox
//! runs the same source plus that table, one point per case (x = case index,
//! y = ulps allowed), and the predicate says whether its answer is CPython's.
//!
//! Values must be CPython's bit for bit, except where CPython calls the C library
//! (glibc) and the guest the `libm` crate (musl's algorithms) or builds on them: erf,
//! erfc, cbrt, exp2, gamma and lgamma may differ by the few ulps in [`ULPS`]; their
//! exceptions and special values must still be exact. lgamma's ulps are those of
//! max(|lgamma(x)|, 8 + |lgamma(-x)| for x < 0): near its zeros CPython's formula
//! subtracts terms that large, so a last-bit difference in `log` is that large too.

use std::path::PathBuf;
use std::process::Command;

use stpr_runtime::{Outcome, PointError, Sandbox, SandboxOptions, Tier, Verdict};

use stpr_testkit::rng::Rng;

/// The ulps a libm-based value may be off from CPython's (see the module doc): one
/// more than the most seen over 45,000 arguments each. cbrt's are glibc's errors
/// (up to 3 ulps from the true cube root, where libm's is correctly rounded).
const ULPS: &[(&str, u32)] = &[
    ("erf", 2),
    ("erfc", 4),
    ("cbrt", 4),
    ("exp2", 2),
    ("gamma", 6),
    ("lgamma", 4),
];

fn sandbox() -> Sandbox {
    Sandbox::with_options(SandboxOptions {
        cache_dir: Some(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache")),
        tier: Tier::Interpreted,
        ..Default::default()
    })
    .unwrap()
}

/// A float as a Python expression that evaluates to exactly it.
fn py(v: f64) -> String {
    if v.is_nan() {
        "NAN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "INF" } else { "-INF" }.into()
    } else {
        // Rust prints the shortest string that reads back as the same double.
        format!("{v:?}")
    }
}

/// Edge values, as Python expressions: floats, ints (big ones included) and bools.
const EDGES: &[&str] = &[
    "0.0",
    "-0.0",
    "INF",
    "-INF",
    "NAN",
    "5e-324",
    "-5e-324",
    "2.2250738585072014e-308",
    "1e-300",
    "1e-20",
    "1e-21",
    "-1e-21",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "0.5",
    "-0.5",
    "1.0",
    "-1.0",
    "2.0",
    "-2.5",
    "3.0",
    "10.0",
    "170.5",
    "171.7",
    "171.62",
    "-170.5",
    "-171.7",
    "-200.5",
    "250.5",
    "-250.5",
    "1024.0",
    "-1075.0",
    "2**70",
    "-2**70",
    "10**30",
    "-7",
    "0",
    "1",
    "True",
    "False",
];

/// Edge values for two-argument functions (their square is taken).
const PAIR_EDGES: &[&str] = &[
    "0.0", "-0.0", "INF", "-INF", "NAN", "5e-324", "1e308", "-1e308", "0.5", "1.0", "-1.0", "2.0",
    "-2.5", "3.0", "2**70", "True",
];

/// Arguments CPython refuses: by type, or an int too big for a float.
const BAD: &[&str] = &["'a'", "None", "[1.0]", "10**400"];

struct Gen {
    rng: Rng,
}

impl Gen {
    fn unit(&mut self) -> f64 {
        self.rng.unit()
    }
    fn below(&mut self, n: u64) -> u64 {
        self.rng.next_u64() % n
    }
    fn sign(&mut self) -> f64 {
        if self.rng.next_u64() & 1 == 0 {
            1.0
        } else {
            -1.0
        }
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// A random sign times 2**e times [1, 2), e uniform in [lo, hi].
    fn wide(&mut self, lo: i32, hi: i32) -> f64 {
        let e = lo + self.below((hi - lo + 1) as u64) as i32;
        self.sign() * (1.0 + self.unit()) * 2f64.powi(e)
    }
    /// Any finite double, evenly over its bit patterns.
    fn bits(&mut self) -> f64 {
        loop {
            let v = f64::from_bits(self.rng.next_u64());
            if v.is_finite() {
                return v;
            }
        }
    }
    /// A random non-negative int of about `bits` bits, as a Python expression.
    fn big(&mut self, bits: u32) -> String {
        let mut parts = vec![format!("{}", self.rng.next_u64() >> 1)];
        for _ in 0..bits / 63 {
            parts.push(format!("{}", self.rng.next_u64() >> 1));
        }
        let mut e = String::new();
        for (i, p) in parts.iter().enumerate() {
            if i > 0 {
                e.push_str(" + ");
            }
            e.push_str(&format!("{p}*2**{}", 63 * i));
        }
        format!("({e})")
    }
}

/// Floats a one-argument float function is tried on besides the edges.
fn random_floats(g: &mut Gen, n: usize, lo: f64, hi: f64) -> Vec<String> {
    let mut out = Vec::new();
    for k in 0..n {
        let v = match k % 6 {
            0 | 1 => g.uniform(lo, hi),
            2 => g.wide(-1074, 1023),
            3 => g.wide(-30, 30),
            4 => g.bits(),
            // Near integers and half-integers.
            _ => {
                let base = (g.uniform(lo, hi) * 2.0).round() / 2.0;
                base + g.sign() * g.wide(-50, -1).abs() * base.abs().max(1.0) * 1e-3
            }
        };
        out.push(format!("({},)", py(v)));
    }
    out
}

fn unary(edges: &[&str], extra: Vec<String>) -> Vec<String> {
    let mut out: Vec<String> = edges.iter().map(|e| format!("({e},)")).collect();
    out.extend(BAD.iter().map(|e| format!("({e},)")));
    out.extend(extra);
    out
}

/// Each function's name and its cases: Python tuple literals of positional arguments,
/// or `(args, kwargs)` pairs written `((...), {...})` when `kwargs` is set. Iterables
/// in them must be re-iterable (no generators): a case may run more than once.
fn cases_for(name: &str, g: &mut Gen) -> (Vec<String>, bool) {
    let mut kw = false;
    let v: Vec<String> = match name {
        "erf" | "erfc" => unary(EDGES, random_floats(g, 400, -7.0, 7.0)),
        "gamma" | "lgamma" => {
            let mut extra = random_floats(g, 400, -200.0, 200.0);
            for n in 1..40 {
                // Integers, and both sides of the poles.
                extra.push(format!("({n}.0,)"));
                extra.push(format!("(-{n}.0,)"));
                extra.push(format!("({},)", py(-(n as f64) + 1e-9)));
                extra.push(format!("({},)", py(-(n as f64) - 1e-9)));
                extra.push(format!("({},)", py(n as f64 + 0.5)));
                extra.push(format!("({},)", py(-(n as f64) - 0.5)));
            }
            for v in [
                1e-19, -1e-19, 1e-300, -1e-300, 171.624, 171.625, 2.55e305, 2.6e305,
            ] {
                extra.push(format!("({},)", py(v)));
            }
            extra.push(format!("({},)", "-2**70"));
            unary(EDGES, extra)
        }
        "cbrt" | "frexp" | "modf" | "ulp" => {
            let mut extra = random_floats(g, 300, -1e6, 1e6);
            for v in [8.0, 27.0, -64.0, 1e300, 1e-300, 0.001, 2f64.powi(-1060)] {
                extra.push(format!("({},)", py(v)));
            }
            unary(EDGES, extra)
        }
        "exp2" => {
            let mut extra = random_floats(g, 300, -1100.0, 1100.0);
            for k in [-1075, -1074, -1073, -1023, -1022, -1, 0, 1, 52, 1023] {
                extra.push(format!("({k},)"));
                extra.push(format!("({k}.5,)"));
            }
            extra.push("(1023.9999999999999,)".into());
            unary(EDGES, extra)
        }
        "remainder" | "nextafter" => {
            let mut out = Vec::new();
            for a in PAIR_EDGES {
                for b in PAIR_EDGES {
                    out.push(format!("({a}, {b})"));
                }
            }
            out.push("('a', 1.0)".into());
            out.push("(1.0, None)".into());
            for k in 0..300 {
                let (a, b) = match k % 4 {
                    0 => (g.uniform(-100.0, 100.0), g.uniform(-10.0, 10.0)),
                    1 => (g.wide(-1074, 1023), g.wide(-1074, 1023)),
                    2 => {
                        // Exact half-way quotients: remainder's tie to even.
                        let b = g.wide(-20, 20);
                        (b * (g.below(1000) as f64 + 0.5), b)
                    }
                    _ => (g.bits(), g.bits()),
                };
                out.push(format!("({}, {})", py(a), py(b)));
            }
            out
        }
        "ldexp" => {
            let xs = [
                "0.0",
                "-0.0",
                "INF",
                "-INF",
                "NAN",
                "5e-324",
                "-5e-324",
                "1e308",
                "-1.5",
                "1.0",
                "0.7",
                "2.2250738585072014e-308",
                "3",
                "True",
                "10**30",
            ];
            let is = [
                "0", "1", "-1", "52", "1023", "1024", "-1022", "-1074", "-1075", "-1076", "-1100",
                "2000", "-2000", "2**31", "-2**31", "2**31-1", "-2**31-1", "2**63", "-2**63",
                "10**30", "-10**30", "True", "False",
            ];
            let mut out = Vec::new();
            for x in xs {
                for i in is {
                    out.push(format!("({x}, {i})"));
                }
            }
            for bad in ["1.0", "2.5", "'3'", "None"] {
                out.push(format!("(1.0, {bad})"));
            }
            out.push("('a', 3)".into());
            for _ in 0..200 {
                let x = g.wide(-1074, 1023);
                let i = g.below(2400) as i64 - 1200;
                out.push(format!("({}, {i})", py(x)));
            }
            out
        }
        "fsum" => fsum_cases(g),
        "prod" => {
            kw = true;
            let mut out: Vec<String> = [
                "(([],), {})",
                "(([2, 3],), {})",
                "(([1.5, 2],), {})",
                "(([2, 3],), {'start': 2.0})",
                "(([],), {'start': 2.5})",
                "(([],), {'start': 'ab'})",
                "(([2],), {'start': 'ab'})",
                "((['ab', 3],), {})",
                "(([True, True],), {})",
                "(([True, True],), {'start': True})",
                "(([1e200, 1e200],), {})",
                "(([1e200, 1e200, 0.0],), {})",
                "(([INF, 0.0],), {})",
                "(([NAN, 2],), {})",
                "(([-0.0, 5],), {})",
                "(([10**400, 1.5],), {})",
                "(([1.5, 10**400],), {})",
                "(([2**70, 10**30, -3],), {})",
                "((range(1, 60),), {})",
                "((tuple(x / 3 for x in range(1, 30)),), {})",
                "(({1.5: 'a', 2: 'b'},), {})",
                "((5,), {})",
                "(([1, 2],), {'start': None})",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            for k in 0..150 {
                let n = 1 + g.below(12);
                let items: Vec<String> = (0..n)
                    .map(|_| match k % 3 {
                        0 => format!("{}", g.below(1 << 40) as i64 - (1 << 39)),
                        1 => py(g.wide(-60, 60)),
                        _ if g.below(2) == 0 => g.big(100),
                        _ => py(g.uniform(-3.0, 3.0)),
                    })
                    .collect();
                out.push(format!("(([{}],), {{}})", items.join(", ")));
            }
            out
        }
        "gcd" | "lcm" => {
            let mut out: Vec<String> = [
                "()",
                "(0,)",
                "(-4,)",
                "(7,)",
                "(True,)",
                "(0, 0)",
                "(0, -5)",
                "(-5, 0)",
                "(12, 18)",
                "(-12, 18)",
                "(12, -18, 30)",
                "(2**70, 10**30)",
                "(2**70, -2**70)",
                "(True, 6)",
                "(False, False)",
                "(2.0, 4)",
                "(4, 2.0)",
                "(1.5,)",
                "(4, 'a')",
                "(3, None)",
                "(1, 2.0)",
                "(10**30, 10**20, 10**25)",
                "(2**64, 2**63)",
                "(2**64 - 1, 2**32 + 1)",
                "(3, 5, 7, 11)",
                "(1, 10**400)",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            for k in 0..200 {
                let common = match k % 4 {
                    0 => format!("{}", 1 + g.below(1000)),
                    1 => g.big(64),
                    2 => g.big(200),
                    _ => "1".into(),
                };
                let n = 2 + g.below(3);
                let items: Vec<String> = (0..n)
                    .map(|_| {
                        let neg = if g.below(3) == 0 { "-" } else { "" };
                        let f = if k % 2 == 0 {
                            format!("{}", g.below(1 << 40))
                        } else {
                            g.big(130)
                        };
                        format!("{neg}{common}*{f}")
                    })
                    .collect();
                out.push(format!("({},)", items.join(", ")));
            }
            out
        }
        "isqrt" => {
            let mut out: Vec<String> = (0..=40).map(|n| format!("({n},)")).collect();
            for s in [
                "-1",
                "-2**70",
                "True",
                "False",
                "2.0",
                "0.0",
                "'4'",
                "None",
                "2**70",
                "10**30",
                "10**30 + 1",
                "2**1000",
                "2**1001",
                "(10**15)**2",
                "(10**15)**2 - 1",
                "2**64",
                "2**64 - 1",
                "2**128 - 1",
            ] {
                out.push(format!("({s},)"));
            }
            for k in 0..200 {
                let r = if k % 2 == 0 {
                    format!("{}", g.rng.next_u64())
                } else {
                    g.big(300)
                };
                let d = ["- 1", "", "+ 1", "+ 2*", "+ 2*"][k % 5];
                let e = if d.ends_with('*') {
                    format!("{r}*{r} {d}{r}")
                } else {
                    format!("{r}*{r} {d}")
                };
                out.push(format!("({e},)"));
            }
            out
        }
        "factorial" => {
            let mut out: Vec<String> = (0..=30).map(|n| format!("({n},)")).collect();
            for s in [
                "100", "170", "171", "500", "1000", "1500", "-1", "-2**70", "2**63", "-2**63-5",
                "10**30", "2.0", "5.0", "True", "False", "'5'", "None",
            ] {
                out.push(format!("({s},)"));
            }
            for _ in 0..100 {
                out.push(format!("({},)", g.below(400)));
            }
            out
        }
        "comb" | "perm" => {
            let mut out: Vec<String> = [
                "(5, 2)",
                "(5, 0)",
                "(5, 5)",
                "(5, 6)",
                "(0, 0)",
                "(0, 1)",
                "(5, 10**30)",
                "(-1, 2)",
                "(5, -2)",
                "(-1, -2)",
                "(5, 2.0)",
                "(5.0, 2)",
                "(True, True)",
                "(10**30, 3)",
                "(2**70, 5)",
                "(10**19, 10**19 - 3)",
                "(10**30, 10**20)",
                "(10**40, 10**30)",
                "(2**64, 2**64 - 1)",
                "(2**64 - 1, 2)",
                "(2**64 - 2, 2)",
                "(2**63 - 1, 2)",
                "(2**63, 3)",
                "(10**30, 10**30 - 2)",
                "('5', 2)",
                "(5, None)",
                "(1000, 500)",
                "(1000, 10)",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            if name == "perm" {
                for s in [
                    "(5,)", "(0,)", "(-1,)", "(2.0,)", "(100,)", "(True,)", "(2**63,)",
                ] {
                    out.push(s.to_string());
                }
            }
            for _ in 0..200 {
                let n = g.below(300);
                let k = g.below(n + 5);
                out.push(format!("({n}, {k})"));
            }
            out
        }
        _ => panic!("no cases for {name}"),
    };
    (v, kw)
}

fn fsum_cases(g: &mut Gen) -> Vec<String> {
    let mut lists: Vec<String> = [
        "[INF, 0.0, 0.0]",
        "[INF, 0.0, -INF]",
        "[0.0, -INF, 1.0, INF]",
        "[NAN]",
        "[NAN, INF]",
        "[INF, -INF, NAN]",
        "[INF, INF]",
        "[-INF, 1.0]",
        "[-INF, -INF, 5.0]",
        "[1e308, 1e308]",
        "[1e308, 1e308, -1e308]",
        "[1e308, -1e308, 1e308]",
        "[1.7976931348623157e308, 9.979201547673598e291]",
        "[1.7976931348623157e308, 9.979201547673597e291]",
        "[1.7976931348623157e308, -9.979201547673598e291, 9.979201547673598e291]",
        "[-0.0]",
        "[-0.0, -0.0]",
        "[]",
        "[0.0]",
        "[-0.0, 0.0]",
        "[5e-324, -5e-324]",
        "[5e-324, 5e-324]",
        "[1e-16, 1.0, 1e16]",
        "[0.1] * 10",
        "[0.1, 0.2, 0.3, -0.6]",
        "[1.0, 2.0**-53]",
        "[1.0, 2.0**-53, 2.0**-106]",
        "[1.0, 2.0**-53, -2.0**-106]",
        "[1.0, -2.0**-54]",
        "[1.0, -2.0**-54, -2.0**-107]",
        "[1.0, -2.0**-54, 2.0**-107]",
        "[2.0**53, 1.0, 2.0**-60]",
        "[2.0**53, -1.0, -2.0**-60]",
        "[2.0**53, 1.0, -2.0**-60]",
        "[2.0**1023, 2.0**1023]",
        "[2.0**1023, 2.0**1023, -2.0**1023]",
        "[1e100, 1.0, -1e100, 1e-100, 1e50, -1.0, -1e50]",
        "[1, 2, 3]",
        "[True, 2]",
        "[10**400]",
        "['a']",
        "[1.0, 'a']",
        "[1e308, 1e308, 'a']",
        "[2**70, 10**30]",
        "tuple(x / 7 for x in range(100))",
        "range(10)",
        "{0.5: 1, 0.25: 2}",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for k in 0..350 {
        let n = 1 + g.below(25) as usize;
        let mut items: Vec<f64> = (0..n)
            .map(|_| match k % 5 {
                0 => g.wide(-80, 80),
                1 => g.wide(-1074, 1023) / 4.0,
                2 => g.uniform(-1.0, 1.0),
                _ => g.wide(-30, 30),
            })
            .collect();
        match k % 5 {
            // Cancellation: each value with its negation (and a little), shuffled.
            3 => {
                for i in 0..n {
                    let v = items[i];
                    items.push(-v * (1.0 + g.wide(-60, -40).abs()));
                }
                for i in (1..items.len()).rev() {
                    items.swap(i, g.below(i as u64 + 1) as usize);
                }
            }
            // Ties: a value, half its ulp, and a nudge either way (or none).
            4 => {
                let a = g.wide(-30, 30);
                let half = (f64::from_bits(a.abs().to_bits() + 1) - a.abs()) / 2.0;
                items = vec![a, g.sign() * half];
                match g.below(3) {
                    0 => items.push(g.sign() * half * 2f64.powi(-(g.below(40) as i32) - 1)),
                    1 => items.push(g.sign() * half * 2f64.powi(-(g.below(40) as i32) - 1) * 3.0),
                    _ => {}
                }
                for i in (1..items.len()).rev() {
                    items.swap(i, g.below(i as u64 + 1) as usize);
                }
            }
            _ => {}
        }
        let items: Vec<String> = items.into_iter().map(py).collect();
        lists.push(format!("[{}]", items.join(", ")));
    }
    lists.into_iter().map(|l| format!("({l},)")).collect()
}

const FUNCTIONS: &[&str] = &[
    "erf",
    "erfc",
    "gamma",
    "lgamma",
    "cbrt",
    "exp2",
    "frexp",
    "modf",
    "ulp",
    "remainder",
    "nextafter",
    "ldexp",
    "fsum",
    "prod",
    "gcd",
    "lcm",
    "isqrt",
    "factorial",
    "comb",
    "perm",
];

/// The source both Pythons run: the cases and `run(i)`.
fn source(name: &str, cases: &[String], kw: bool) -> String {
    let call = if kw {
        format!("math.{name}(*CASES[i][0], **CASES[i][1])")
    } else {
        format!("math.{name}(*CASES[i])")
    };
    format!(
        r#"import math
INF = float('inf')
NAN = float('nan')
CASES = [
{}
]

def enc(r):
    t = type(r).__name__
    if t == 'float':
        return (t, r.hex())
    if t == 'int':
        return (t, hex(r))
    if t == 'tuple':
        return (t,) + tuple([enc(v) for v in r])
    return (t, repr(r))

def run(i):
    try:
        return enc({call})
    except Exception as e:
        return ('raise', type(e).__name__, str(e))
"#,
        cases
            .iter()
            .map(|c| format!("    {c},"))
            .collect::<Vec<_>>()
            .join("\n")
    )
}

/// What python3 appends to print CPython's answers, with the ulp of float ones.
const PYTHON_DRIVER: &str = r#"
def ulp_of(i, w):
    if w[0] != 'float':
        return None
    v = float.fromhex(w[1])
    if v != v or v == INF or v == -INF:
        return None
    s = abs(v)
    if NAME == 'lgamma':
        x = float(CASES[i][0])
        s = max(s, 8.0 + (abs(math.lgamma(-x)) if x < 0 else 0.0))
    return math.ulp(s).hex()

print('WANT = [')
for i in range(len(CASES)):
    w = run(i)
    print('    ' + repr((w, ulp_of(i, w))) + ',')
print(']')
"#;

/// What the sandbox appends (after python3's table): the predicate, true iff case x's
/// answer is CPython's, within y ulps for a finite float; z = 1 prints the differences.
const PREDICATE: &str = r#"
def close(got, want, ulp, tol):
    if got == want:
        return True
    if tol == 0 or ulp is None or got[0] != 'float' or want[0] != 'float':
        return False
    a = float.fromhex(got[1])
    b = float.fromhex(want[1])
    if a != a or a == INF or a == -INF:
        return False
    return abs(a - b) <= tol * float.fromhex(ulp)

def is_in_constraints_math(x, y, z):
    i = int(x)
    got = run(i)
    want, ulp = WANT[i]
    ok = close(got, want, ulp, y)
    if not ok and z == 1.0:
        print('case', i, CASES[i], 'stpr', got, 'cpython', want)
    return ok
"#;

fn python3_is_311() -> bool {
    Command::new("python3")
        .args(["-c", "import sys; assert sys.version_info[:2] == (3, 11)"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// What one function's cases gave.
#[derive(Default)]
struct Tally {
    cases: usize,
    /// Cases whose answer is not CPython's bit for bit.
    differing: usize,
    /// The largest tolerance (of 1, 2, 3, 4, 6, 8, 16, 32, 64 ulps) a differing case
    /// needed, and whether some passed at none of them.
    worst: u32,
    beyond: bool,
    failures: Vec<String>,
}

/// Cases per predicate source are capped by its text: the module body is compiled
/// within the load's fuel.
const CHUNK_CHARS: usize = 24_000;

/// Runs one chunk of `name`'s cases in python3 and in the sandbox, adding to `t`.
fn check_chunk(sb: &Sandbox, name: &str, cases: &[String], kw: bool, part: usize, t: &mut Tally) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("math_module");
    std::fs::create_dir_all(&dir).unwrap();
    let src = source(name, cases, kw);
    let file = dir.join(format!("{name}.{part}.py"));
    std::fs::write(&file, format!("{src}NAME = '{name}'\n{PYTHON_DRIVER}")).unwrap();
    let out = Command::new("python3").arg(&file).output().unwrap();
    assert!(
        out.status.success(),
        "{name}: python3 failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let want = String::from_utf8(out.stdout).unwrap();
    let full = format!("{src}\n{want}{PREDICATE}");
    std::fs::write(dir.join(format!("{name}.{part}.stpr.py")), &full).unwrap();
    let mut p = sb
        .load(&full, None)
        .unwrap_or_else(|e| panic!("{name}: the predicate did not load: {e}"));
    let n = cases.len();
    let at = |p: &mut stpr_runtime::Predicate, idx: &[usize], tol: f64, show: bool| {
        let pts: Vec<[f64; 3]> = idx
            .iter()
            .map(|&i| [i as f64, tol, if show { 1.0 } else { 0.0 }])
            .collect();
        let e = p.evaluate(&pts);
        for (v, &i) in e.verdicts.iter().zip(idx) {
            assert!(
                matches!(v, Verdict::Forbidden | Verdict::Allowed),
                "{name}: case {} gave {v:?}: {:?}",
                cases[i],
                e.message
            );
        }
        e.verdicts
    };
    let all: Vec<usize> = (0..n).collect();
    let exact = at(&mut p, &all, 0.0, false);
    let mut off: Vec<usize> = (0..n).filter(|&i| exact[i] != Verdict::Forbidden).collect();
    t.cases += n;
    t.differing += off.len();
    for tol in [1, 2, 3, 4, 6, 8, 16, 32, 64] {
        if off.is_empty() {
            break;
        }
        let v = at(&mut p, &off, tol as f64, false);
        if v.contains(&Verdict::Forbidden) {
            t.worst = t.worst.max(tol);
        }
        off = off
            .iter()
            .zip(&v)
            .filter(|(_, v)| **v != Verdict::Forbidden)
            .map(|(i, _)| *i)
            .collect();
    }
    t.beyond |= !off.is_empty();
    let allowed = ULPS.iter().find(|u| u.0 == name).map_or(0, |u| u.1);
    let v = at(&mut p, &all, allowed as f64, false);
    let bad: Vec<usize> = (0..n).filter(|&i| v[i] != Verdict::Forbidden).collect();
    if !bad.is_empty() {
        at(&mut p, &bad, allowed as f64, true);
        t.failures.push(format!(
            "{name}: {} of {n} cases differ from CPython by more than {allowed} ulps:\n{}",
            bad.len(),
            p.output()
        ));
    }
}

#[test]
fn math_functions_match_cpython() {
    assert!(
        python3_is_311(),
        "this test compares with CPython 3.11: put python3 (3.11) on the PATH"
    );
    let sb = sandbox();
    let mut g = Gen {
        rng: Rng(0x6d61_7468_5f6d_6f64),
    };
    let (mut total, mut failures) = (0usize, Vec::new());
    for &name in FUNCTIONS {
        let (cases, kw) = cases_for(name, &mut g);
        assert!(cases.len() >= 60, "{name}: only {} cases", cases.len());
        let mut t = Tally::default();
        let (mut from, mut part) = (0, 0);
        while from < cases.len() {
            let (mut to, mut chars) = (from, 0);
            while to < cases.len() && (to == from || chars + cases[to].len() <= CHUNK_CHARS) {
                chars += cases[to].len();
                to += 1;
            }
            check_chunk(&sb, name, &cases[from..to], kw, part, &mut t);
            (from, part) = (to, part + 1);
        }
        assert_eq!(t.cases, cases.len());
        println!(
            "{name:10} {:4} cases, {:3} not bit-exact{}",
            t.cases,
            t.differing,
            if t.beyond {
                ", some by more than 64 ulps or not floats".to_string()
            } else if t.differing > 0 {
                format!(", at most {} ulps", t.worst)
            } else {
                String::new()
            }
        );
        total += t.cases;
        failures.extend(t.failures);
    }
    println!(
        "math vs CPython: {total} cases over {} functions",
        FUNCTIONS.len()
    );
    assert!(total >= 5000, "only {total} cases");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A factorial (or comb, perm, prod) too big for the budget ends its point as a limit,
/// not as a hang, a crash of the host or a Python exception: the guest is wasm, and
/// fuel is charged inside the native math code like anywhere else.
#[test]
fn huge_integer_results_hit_a_limit() {
    let src = r#"import math
def is_in_constraints_big(x, y, z):
    if x == 0.0:
        return math.factorial(10**7) > 0
    if x == 1.0:
        return math.factorial(2**62) > 0
    if x == 2.0:
        return math.comb(10**30, 10**18) > 0
    if x == 3.0:
        return math.perm(2**62, 2**61) > 0
    if x == 4.0:
        return math.prod(range(1, 10**7)) > 0
    if x == 5.0:
        return math.lcm(*range(1, 10**6)) > 0
    return math.factorial(20) == 2432902008176640000
"#;
    let sb = sandbox();
    let mut p = sb.load(src, None).unwrap();
    let pts: Vec<[f64; 3]> = (0..7).map(|i| [i as f64, 0.0, 0.0]).collect();
    let e = p.evaluate(&pts);
    println!("huge results: {:?}", e.verdicts);
    for (i, v) in e.verdicts.iter().enumerate().take(6) {
        assert!(
            matches!(
                v,
                Verdict::Error(PointError::OutOfFuel) | Verdict::Error(PointError::MemoryLimit)
            ),
            "point {i}: {v:?} ({:?})",
            e.message
        );
    }
    assert_eq!(e.verdicts[6], Verdict::Forbidden);

    // In the module body, against the load's fuel.
    let body = "import math\nBIG = math.factorial(10**8)\ndef is_in_constraints_big(x, y, z):\n    return True\n";
    let err = sb
        .load(body, None)
        .err()
        .expect("a huge factorial at load was not stopped");
    assert!(
        matches!(err.audit.outcome, Outcome::OutOfFuel | Outcome::MemoryLimit),
        "{err}"
    );
}

/// A predicate written with math.erf and friends loads (on the interpreted tier: the
/// lowering refuses them) and answers as CPython does.
#[test]
fn predicates_using_the_new_functions_load() {
    let src = r#"import math
def is_in_constraints_heat(x, y, z):
    d = math.hypot(x - 1.0, y + 0.5)
    p = 0.5 * math.erfc(d / math.sqrt(2.0))
    return p > 0.1 and math.gcd(int(abs(x) * 10), 6) != 1 or math.lgamma(abs(z) + 1.0) > 3.0
"#;
    let sb = Sandbox::with_options(SandboxOptions {
        cache_dir: Some(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("stpr-cache")),
        ..Default::default()
    })
    .unwrap();
    let mut p = sb.load(src, None).unwrap_or_else(|e| panic!("{e}"));
    println!("tier {:?}: {}", p.tier(), p.tier_reason().unwrap_or(""));
    let mut rng = Rng(0x1357_9bdf);
    let pts: Vec<[f64; 3]> = (0..400)
        .map(|_| {
            [
                rng.unit() * 6.0 - 3.0,
                rng.unit() * 6.0 - 3.0,
                rng.unit() * 10.0 - 5.0,
            ]
        })
        .collect();
    let got = p.evaluate(&pts).verdicts;
    let listing: Vec<String> = pts
        .iter()
        .map(|q| format!("({}, {}, {})", py(q[0]), py(q[1]), py(q[2])))
        .collect();
    let script = format!(
        "{src}\nfor q in [{}]:\n    print(1 if is_in_constraints_heat(*q) else 0)\n",
        listing.join(", ")
    );
    let out = Command::new("python3")
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let want: Vec<Verdict> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            if l == "1" {
                Verdict::Forbidden
            } else {
                Verdict::Allowed
            }
        })
        .collect();
    assert_eq!(want.len(), pts.len());
    let forbidden = want.iter().filter(|v| **v == Verdict::Forbidden).count();
    assert!(
        forbidden > 20 && forbidden < 380,
        "{forbidden} forbidden: a weak test"
    );
    assert_eq!(got, want);
}
