"""Random predicate programs and CPython's answers, for runtime/tests/oracle.rs.

    python3 gen.py --seed S --count N --out DIR       generate N programs
    python3 gen.py --seed S --start I --count 1 --out DIR   program I alone
    python3 gen.py --seed S --sources SRC --out DIR   the .py files of SRC instead
    python3 gen.py --out DIR --platform NAME --points K,...   does the platform decide?

The last prints one 0/1 per listed point of DIR/NAME.pts: 1 where the platform decides
CPython's answer (verdict or exception), which changes when libm results (math's
transcendental functions, float `**`) move one ulp (one call site at a time, or many
in patterns of up, down and unchanged), or when copysign reads a NaN's sign the other
way: README's two platform differences, which stpr may resolve otherwise.

Each program is a module defining `is_in_constraints_<obj>(x, y, z)` from a grammar
of what stpr's lowering (lower/) compiles: int and float mixing, tuples and lists,
`in`, comprehensions, any/all/min/max/sum/len, chained comparisons, ternaries, early
returns, unrolled loops, helpers, module constants, math functions, try/except, with
special values (both zeros, infinities, NaNs, subnormals, 2**53 +- 1, big ints, 1e308)
in constants and points. A program whose answers are the same at every point is drawn
again (a few times), so most programs decide something.

For each program NAME, DIR gets:
    NAME.py      the source
    NAME.pts     little-endian f64 (x, y, z) triples: the points, then the box samples
    NAME.box     little-endian f64 [xlo, xhi, ylo, yhi, zlo, zhi] per box
    NAME.meta    "points P" (how many of NAME.pts are points), then "START COUNT" per
                 box: its samples in NAME.pts, START counted from the first sample
    NAME.cpy     CPython's verdict byte per point of NAME.pts (0 allowed, 1 forbidden,
                 2 raised, 3 not a real bool: tests/run_python.py's codes)
    NAME.exc     one line per point of NAME.pts: the exception's type name, or "-"
and DIR/manifest lists the names. Programs depend only on (seed, index); points and
boxes only on (seed, name, source), so a saved program replays with its points.
"""

import argparse
import ast
import math
import os
import random
import struct
import sys

# Constructs left out of generation while a known bug makes them disagree. Removing a
# name here brings the construct back.
EXCLUDE = {
}

F, I, B = "f", "i", "b"

PLAIN_FLOATS = ["0.0", "1.0", "2.0", "0.5", "-1.0", "3.0", "0.25", "-0.5", "10.0", "1.5"]
# Special floats, written as a program would (each is an expression of its own).
SPECIAL_FLOATS = [
    "0.0",
    "-0.0",
    "{m}inf",
    "-{m}inf",
    "{m}nan",
    "float('nan')",
    "float('inf')",
    "float('-inf')",
    "({m}inf - {m}inf)",
    "5e-324",
    "-5e-324",
    "2.2250738585072014e-308",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "9007199254740992.0",
    "9007199254740993.0",
    "1e16",
    "{m}pi",
    "{m}tau",
    "{m}e",
]
# Ints that fit 64 bits but not a float, or sit at i64's ends.
SPECIAL_INTS = [
    "(2 ** 53 + 1)",
    "(2 ** 53 - 1)",
    "(2 ** 53)",
    "(2 ** 62)",
    "(-(2 ** 62))",
    "9223372036854775807",
    "(-9223372036854775807 - 1)",
    "0",
    "-1",
]
# Ints past 64 bits: such a module stays interpreted (the lowering refuses them).
BIG_INTS = ["(2 ** 64)", "(10 ** 20)", "(-(2 ** 64) - 1)", "(2 ** 63)", "(3 ** 41)"]

MATH_F1 = ["sqrt", "exp", "log", "log2", "log10", "sin", "cos", "tan", "asin", "acos",
           "atan", "fabs", "radians", "degrees"]
MATH_I1 = ["floor", "ceil", "trunc"]
MATH_B1 = ["isnan", "isinf", "isfinite"]
MATH_CONSTS = ["pi", "e", "tau", "inf", "nan"]
HANDLERS = [
    "ZeroDivisionError",
    "ValueError",
    "OverflowError",
    "ArithmeticError",
    "Exception",
    "(ValueError, ZeroDivisionError)",
    "(OverflowError, ValueError)",
    "TypeError",
    "IndexError",
]
CMP = ["<", "<=", ">", ">=", "==", "!="]


class Scope:
    """Names visible in a function body: name -> type; `seqs` are the tuple names."""

    def __init__(self, names, seqs, depth):
        self.names = dict(names)
        self.depth = depth
        self.seqs = seqs

    def child(self, extra=None):
        s = Scope(self.names, self.seqs, self.depth)
        s.names.update(extra or {})
        return s

    def of(self, ty):
        return [n for n, t in self.names.items() if t == ty]


class Prog:
    def __init__(self, rng):
        self.rng = rng
        self.scale = rng.choice([1.0, 1.0, 2.5, 4.0, 10.0, 100.0])
        self.style = rng.choices(["math", "alias", "from"], [6, 1, 2])[0]
        self.used_math = set()
        self.consts = {}  # name -> (type, source)
        self.seqs = {}  # name -> ("f", n) float tuple/list, ("p", n) pairs, ("i", n) ints
        self.helpers = []  # (name, [params], [defaults], return type)
        self.counter = 0
        self.specials = rng.random() < 0.85
        self.big_ints = rng.random() < 0.04
        self.non_bool = rng.random() < 0.06
        self.ret_ty = B
        self.lambdas = []  # lambdas bound in the predicate (name)

    # ------------------------------------------------------------------ helpers

    def p(self, x):
        return self.rng.random() < x

    def fresh(self, prefix):
        self.counter += 1
        return f"{prefix}{self.counter}"

    def m(self, name):
        """A math name as the import style spells it."""
        self.used_math.add(name)
        if self.style == "alias":
            return f"m.{name}"
        if self.style == "from":
            return name
        return f"math.{name}"

    def special(self, s):
        if "{m}" not in s:
            return s
        # The name after {m} is the math attribute.
        out, rest = "", s
        while "{m}" in rest:
            a, rest = rest.split("{m}", 1)
            name = ""
            while rest and (rest[0].isalpha()):
                name += rest[0]
                rest = rest[1:]
            out += a + self.m(name)
        return out + rest

    def float_lit(self, allow_special=True):
        r = self.rng.random()
        if allow_special and self.specials and r < 0.1:
            return self.special(self.rng.choice(SPECIAL_FLOATS))
        if r < 0.4:
            return self.rng.choice(PLAIN_FLOATS)
        v = round(self.rng.uniform(-self.scale, self.scale), self.rng.choice([1, 2, 3]))
        return repr(float(v))

    def int_lit(self):
        r = self.rng.random()
        if self.big_ints and r < 0.15:
            return self.rng.choice(BIG_INTS)
        if self.specials and r < 0.2:
            return self.rng.choice(SPECIAL_INTS)
        return str(self.rng.randint(-4, 9))

    # ---------------------------------------------------------------- constants

    def make_consts(self):
        for _ in range(self.rng.randint(0, 4)):
            kind = self.rng.choices(["f", "i", "ft", "pt", "it", "fl"], [4, 2, 4, 2, 1, 1])[0]
            name = self.fresh({"f": "C", "i": "N", "ft": "K", "pt": "P", "it": "J", "fl": "L"}[kind])
            if kind == "f":
                self.consts[name] = (F, self.float_lit())
            elif kind == "i":
                self.consts[name] = (I, self.int_lit())
            elif kind in ("ft", "fl"):
                n = self.rng.randint(1, 5)
                items = [self.float_lit() for _ in range(n)]
                src = ", ".join(items)
                src = f"[{src}]" if kind == "fl" else f"({src},)" if n == 1 else f"({src})"
                self.consts[name] = ("seq", src)
                self.seqs[name] = ("f", n)
            elif kind == "it":
                n = self.rng.randint(1, 4)
                items = [str(self.rng.randint(-3, 6)) for _ in range(n)]
                self.consts[name] = ("seq", "(" + ", ".join(items) + ",)")
                self.seqs[name] = ("i", n)
            else:
                n = self.rng.randint(1, 4)
                items = [f"({self.float_lit(False)}, {self.float_lit()})" for _ in range(n)]
                self.consts[name] = ("seq", "(" + ", ".join(items) + ",)")
                self.seqs[name] = ("p", n)
        # A constant computed from another (module code runs at load time).
        fl = [n for n, (t, _) in self.consts.items() if t == F]
        if fl and self.p(0.3):
            a = self.rng.choice(fl)
            op = self.rng.choice(["*", "+", "-", "/"])
            rhs = self.rng.choice(["2.0", "0.5", "3.0"])
            self.consts[self.fresh("D")] = (F, f"{a} {op} {rhs}")

    # -------------------------------------------------------------- expressions

    def fexpr(self, s, d):
        """A float-valued expression."""
        rng = self.rng
        if d <= 0 or self.p(0.22):
            return self.fleaf(s)
        k = rng.choices(
            ["arith", "div", "pow", "neg", "m1", "m2", "abs", "minmax", "tern", "helper",
             "reduce", "mixi", "floatof", "sub", "listmin"],
            [14, 5, 4, 2, 7, 4, 3, 4, 2, 3, 3, 3, 1, 2, 1],
        )[0]
        e = lambda: self.fexpr(s, d - 1)
        if k == "arith":
            return f"({e()} {rng.choice(['+', '-', '*', '+', '-', '*'])} {e()})"
        if k == "div":
            return f"({e()} {rng.choice(['/', '//', '%'])} {e()})"
        if k == "pow":
            return self.pow_expr(s, d)
        if k == "neg":
            return f"(-{e()})"
        if k == "m1":
            f = rng.choice(MATH_F1)
            a = e()
            if f in ("sqrt", "log", "log2", "log10") and self.p(0.5):
                a = f"(abs({a}) + {rng.choice(['0.5', '1.0', '1e-9'])})"
            if f in ("asin", "acos") and self.p(0.5):
                a = f"{self.m('sin')}({a})"
            if f == "exp" and self.p(0.3):
                a = f"{self.m('cos')}({a})"
            return f"{self.m(f)}({a})"
        if k == "m2":
            f = rng.choice(["atan2", "pow", "copysign", "fmod", "hypot", "hypot", "log", "dist"])
            if f == "hypot":
                n = rng.choice([1, 2, 2, 3, 4])
                return f"{self.m('hypot')}({', '.join(e() for _ in range(n))})"
            if f == "dist":
                n = rng.choice([1, 2, 3])
                p = ", ".join(e() for _ in range(n))
                q = ", ".join(self.fleaf(s) for _ in range(n))
                return f"{self.m('dist')}(({p},), ({q},))"
            if f == "log":
                return f"{self.m('log')}({e()}, {rng.choice(['2', '10.0', '0.5', '1', e()])})"
            return f"{self.m(f)}({e()}, {e()})"
        if k == "abs":
            return f"abs({e()})"
        if k == "minmax":
            f = rng.choice(["min", "max"])
            if self.p(0.03):
                return f"{f}({self.rng.choice(['0', '1', '-2'])}, {e()})"
            n = rng.choice([2, 2, 3])
            return f"{f}({', '.join(e() for _ in range(n))})"
        if k == "tern":
            return f"({e()} if {self.bexpr(s, d - 1)} else {e()})"
        if k == "helper":
            if self.lambdas and self.p(0.3):
                return f"{rng.choice(self.lambdas)}({e()})"
            h = [x for x in self.helpers if x[3] == F]
            if not h:
                return f"({e()} * {e()})"
            return self.call_helper(s, d, rng.choice(h))
        if k == "reduce":
            return self.freduce(s, d)
        if k == "mixi":
            op = rng.choice(["+", "-", "*", "/", "/", "**"])
            i = self.iexpr(s, d - 1)
            if op == "**":
                return f"({e()} ** {rng.choice(['2', '3', '-1', '0'])})"
            if op == "/" and self.p(0.4):
                return f"({i} / {self.iexpr(s, d - 1)})"
            return f"({e()} {op} {i})" if self.p(0.5) else f"({i} {op} {e()})"
        if k == "floatof":
            if self.big_ints and self.p(0.3):
                # Just above the largest float: CPython rounds down to it.
                return "float(2 ** 1024 - 2 ** 971 + 2 ** 960)"
            return f"float({self.iexpr(s, d - 1) if self.p(0.6) else e()})"
        if k == "sub":
            return self.subscript(s, "f") or self.fleaf(s)
        if k == "listmin":
            seq = self.seq_of("f")
            if not seq:
                return self.fleaf(s)
            return f"{rng.choice(['min', 'max', 'sum'])}({seq})"
        raise AssertionError(k)

    def pow_expr(self, s, d):
        rng = self.rng
        base = self.fexpr(s, d - 1)
        r = rng.random()
        if r < 0.35:
            return f"({base} ** {rng.choice(['2', '3', '-1', '-2', '0', '4', '1'])})"
        if r < 0.5:
            return f"({base} ** {rng.choice(['2.0', '-1.0', '3.0', '0.0'])})"
        if r < 0.7:
            # A fractional exponent over a possibly negative base is a complex number,
            # which the lowering refuses to compare: the base is made non-negative.
            exp = rng.choice(["0.5", "1.5", "-0.5", self.fexpr(s, d - 1)])
            return f"(abs({base}) ** {exp})"
        if r < 0.8:
            return f"{self.m('pow')}({base}, {self.fexpr(s, d - 1)})"
        if r < 0.9:
            return f"pow({base}, {rng.choice(['2', '3', '2.0', '-1'])})"
        if r < 0.95:
            return f"({self.m('exp')}({base}) ** {self.fexpr(s, d - 1)})"
        return f"({self.float_lit()} ** {rng.choice(['2', '-1', '3.0', '0'])})"

    def fleaf(self, s):
        rng = self.rng
        r = rng.random()
        floats = s.of(F)
        params = [n for n in floats if n in ("x", "y", "z")] or floats
        local = [n for n in floats if n not in ("x", "y", "z")] or floats
        if r < 0.4 and params:
            return rng.choice(params)
        if r < 0.68 and local:
            return rng.choice(local)
        if r < 0.8:
            return self.float_lit()
        cf = [n for n, (t, _) in self.consts.items() if t == F]
        if r < 0.9 and cf:
            return rng.choice(cf)
        sub = self.subscript(s, "f")
        if sub and r < 0.96:
            return sub
        if self.p(0.5):
            return self.m(rng.choice(["pi", "e", "tau"]))
        return self.float_lit()

    def seq_of(self, kind):
        c = [n for n, (k, _) in self.seqs.items() if k == kind]
        return self.rng.choice(c) if c else None

    def subscript(self, s, kind):
        """`K[j]` (a float of a float sequence or of a pair) or `J[j]` (an int)."""
        rng = self.rng
        if kind == "f":
            c = [n for n, (k, _) in self.seqs.items() if k in ("f", "p")]
        else:
            c = [n for n, (k, _) in self.seqs.items() if k == "i"]
        if not c:
            return None
        seq = rng.choice(c)
        n = self.seqs[seq][1]
        # Rarely past the end: an IndexError at every point.
        j = rng.randint(-n, n) if self.p(0.03) else rng.randint(-n, n - 1)
        if self.seqs[seq][0] == "p":
            return f"{seq}[{j}][{rng.randint(0, 1)}]"
        return f"{seq}[{j}]"

    def freduce(self, s, d):
        """min/max/sum over a comprehension of a constant sequence."""
        rng = self.rng
        seq = self.seq_of("f")
        pairs = self.seq_of("p")
        f = rng.choice(["min", "max", "sum", "sum", "min"])
        c = self.fresh("c")
        if pairs and (not seq or self.p(0.4)):
            a, b = self.fresh("a"), self.fresh("b")
            inner = s.child({a: F, b: F})
            elt = f"{self.m('hypot')}({self.fleaf(s)} - {a}, {self.fleaf(s)} - {b})" if self.p(0.5) \
                else self.fexpr(inner, d - 1)
            gen = f"for {a}, {b} in {pairs}"
        elif seq:
            inner = s.child({c: F})
            elt = f"abs({self.fleaf(s)} - {c})" if self.p(0.4) else self.fexpr(inner, d - 1)
            gen = f"for {c} in {seq}"
        else:
            k = rng.randint(1, 4)
            inner = s.child({c: I})
            elt = self.fexpr(inner, d - 1)
            gen = f"for {c} in range({k})"
            if c not in elt:
                elt = f"({elt} * {c})"
        cond = ""
        if self.p(0.25):
            cond = f" if {self.bexpr(inner, d - 1)}"
        if self.p(0.3):
            return f"{f}([{elt} {gen}{cond}])"
        # A filtered sum is the int 0 where nothing passes: mostly a float start.
        if f == "sum" and (cond and self.p(0.8) or self.p(0.3)):
            return f"sum(({elt} {gen}{cond}), {self.float_lit(False)})"
        return f"{f}({elt} {gen}{cond})"

    def call_helper(self, s, d, h):
        name, params, defaults, _ = h
        args = []
        kw = []
        for i, p in enumerate(params):
            if defaults[i] is not None and self.p(0.4):
                continue
            if i > 0 and self.p(0.15):
                kw.append(f"{p}={self.fexpr(s, d - 1)}")
            elif kw:
                kw.append(f"{p}={self.fexpr(s, d - 1)}")
            else:
                args.append(self.fexpr(s, d - 1))
        return f"{name}({', '.join(args + kw)})"

    def iexpr(self, s, d):
        """An int-valued expression."""
        rng = self.rng
        if d <= 0 or self.p(0.3):
            return self.ileaf(s)
        k = rng.choices(
            ["conv", "arith", "div", "neg", "abs", "pow", "len", "minmax", "tern", "booli", "sub"],
            [8, 5, 3, 1, 1, 1, 2, 1, 1, 1, 1],
        )[0]
        e = lambda: self.iexpr(s, d - 1)
        if k == "conv":
            f = rng.choice(["int", "round", "floor", "ceil", "trunc", "int"])
            a = self.fexpr(s, d - 1)
            if f in MATH_I1:
                return f"{self.m(f)}({a})"
            return f"{f}({a})"
        if k == "arith":
            return f"({e()} {rng.choice(['+', '-', '*'])} {e()})"
        if k == "div":
            return f"({e()} {rng.choice(['//', '%'])} {e()})"
        if k == "neg":
            return f"(-{e()})"
        if k == "abs":
            return f"abs({e()})"
        if k == "pow":
            return f"({e()} ** {rng.choice(['0', '1', '2', '3', '5'])})"
        if k == "len":
            seq = self.seq_of("f") or self.seq_of("p") or self.seq_of("i")
            if not seq:
                return f"len(({self.fleaf(s)}, {self.fleaf(s)}))"
            if self.p(0.5):
                kind = self.seqs[seq][0]
                c = self.fresh("c")
                if kind == "p":
                    a, b = self.fresh("a"), self.fresh("b")
                    inner = s.child({a: F, b: F})
                    return f"len([{a} for {a}, {b} in {seq} if {self.bexpr(inner, d - 1)}])"
                inner = s.child({c: F if kind == "f" else I})
                return f"len([{c} for {c} in {seq} if {self.bexpr(inner, d - 1)}])"
            return f"len({seq})"
        if k == "minmax":
            return f"{rng.choice(['min', 'max'])}({e()}, {e()})"
        if k == "tern":
            return f"({e()} if {self.bexpr(s, d - 1)} else {e()})"
        if k == "booli":
            return f"({self.bexpr(s, d - 1)} + {e()})"
        if k == "sub":
            return self.subscript(s, "i") or self.ileaf(s)
        raise AssertionError(k)

    def ileaf(self, s):
        ints = s.of(I)
        r = self.rng.random()
        if r < 0.4 and ints:
            return self.rng.choice(ints)
        ci = [n for n, (t, _) in self.consts.items() if t == I]
        if r < 0.55 and ci:
            return self.rng.choice(ci)
        if r < 0.75:
            return f"int({self.rng.choice(s.of(F) or ['x'])})" if self.p(0.5) else \
                f"round({self.rng.choice(s.of(F) or ['x'])})"
        return self.int_lit()

    def bexpr(self, s, d):
        """A bool-valued expression."""
        rng = self.rng
        if d <= 0 or self.p(0.15):
            return self.cmp(s, 0)
        k = rng.choices(
            ["cmp", "chain", "not", "andor", "in", "mathb", "close", "anyall", "helper",
             "bvar", "bool", "bits", "eqspecial"],
            [12, 4, 2, 5, 3, 2, 1, 3, 2, 2, 1, 1, 1],
        )[0]
        if k == "cmp":
            return self.cmp(s, d - 1)
        if k == "chain":
            a = self.fexpr(s, d - 1)
            b = self.fexpr(s, d - 1) if self.p(0.6) else self.iexpr(s, d - 1)
            c = self.fexpr(s, d - 1)
            o1, o2 = rng.choice(CMP[:4]), rng.choice(CMP)
            if self.p(0.2):
                return f"({a} {o1} {b} {o2} {c} {rng.choice(CMP[:4])} {self.fleaf(s)})"
            return f"({a} {o1} {b} {o2} {c})"
        if k == "not":
            return f"(not {self.bexpr(s, d - 1)})"
        if k == "andor":
            n = rng.choice([2, 2, 3])
            op = rng.choice([" and ", " or "])
            return "(" + op.join(self.bexpr(s, d - 1) for _ in range(n)) + ")"
        if k == "in":
            return self.in_expr(s, d)
        if k == "mathb":
            return f"{self.m(rng.choice(MATH_B1))}({self.fexpr(s, d - 1)})"
        if k == "close":
            kw = rng.choice(["", ", rel_tol=1e-3", ", abs_tol=0.5", ", rel_tol=0.1, abs_tol=1e-9",
                             ", abs_tol=0.0"])
            return f"{self.m('isclose')}({self.fexpr(s, d - 1)}, {self.fexpr(s, d - 1)}{kw})"
        if k == "anyall":
            return self.anyall(s, d)
        if k == "helper":
            h = [x for x in self.helpers if x[3] == B]
            if not h:
                return self.cmp(s, d - 1)
            return self.call_helper(s, d, rng.choice(h))
        if k == "bvar":
            bs = s.of(B)
            return rng.choice(bs) if bs else self.cmp(s, d - 1)
        if k == "bool":
            return f"bool({self.fexpr(s, d - 1) if self.p(0.6) else self.iexpr(s, d - 1)})"
        if k == "bits":
            return f"({self.cmp(s, d - 1)} {rng.choice(['&', '|'])} {self.cmp(s, d - 1)})"
        if k == "eqspecial":
            v = self.special(rng.choice(SPECIAL_FLOATS)) if self.specials else self.float_lit()
            return f"({self.fexpr(s, d - 1)} {rng.choice(['==', '!=', '<', '>='])} {v})"
        raise AssertionError(k)

    def cmp(self, s, d):
        rng = self.rng
        op = rng.choice(CMP + ["<", ">", "<=", ">="])
        r = rng.random()
        if r < 0.6:
            return f"({self.fexpr(s, d)} {op} {self.fexpr(s, d)})"
        if r < 0.85:
            a, b = self.fexpr(s, d), self.iexpr(s, d)
            return f"({a} {op} {b})" if self.p(0.5) else f"({b} {op} {a})"
        return f"({self.iexpr(s, d)} {op} {self.iexpr(s, d)})"

    def in_expr(self, s, d):
        rng = self.rng
        neg = " not in " if self.p(0.4) else " in "
        r = rng.random()
        if r < 0.4:
            seq = self.seq_of("f")
            if seq:
                return f"({self.fexpr(s, d - 1)}{neg}{seq})"
        if r < 0.6:
            seq = self.seq_of("i")
            if seq:
                return f"({self.iexpr(s, d - 1)}{neg}{seq})"
        if r < 0.7:
            # The same object on both sides: `in` tests identity before `==`.
            seq = self.seq_of("f")
            if seq:
                return f"({self.subscript(s, 'f')}{neg}{seq})"
        n = rng.randint(1, 4)
        if self.p(0.5):
            items = [self.float_lit() if self.p(0.6) else self.fexpr(s, d - 1) for _ in range(n)]
            lhs = self.fexpr(s, d - 1)
        else:
            items = [self.int_lit() if self.p(0.7) else self.iexpr(s, d - 1) for _ in range(n)]
            lhs = self.iexpr(s, d - 1) if self.p(0.6) else self.fexpr(s, d - 1)
        seq = "(" + ", ".join(items) + ",)" if self.p(0.7) else "[" + ", ".join(items) + "]"
        return f"({lhs}{neg}{seq})"

    def anyall(self, s, d):
        rng = self.rng
        f = rng.choice(["any", "all"])
        seq = self.seq_of("f")
        pairs = self.seq_of("p")
        if not seq and not pairs or self.p(0.15):
            n = rng.randint(1, 3)
            if self.p(0.5):
                return f"{f}(({', '.join(self.bexpr(s, d - 1) for _ in range(n))},))"
            c = self.fresh("i")
            inner = s.child({c: I})
            return f"{f}({self.bexpr(inner, d - 1)} for {c} in range({rng.randint(0, 4)}))"
        if pairs and (not seq or self.p(0.4)):
            a, b = self.fresh("a"), self.fresh("b")
            inner = s.child({a: F, b: F})
            gen = f"for {a}, {b} in {pairs}"
        else:
            c = self.fresh("c")
            inner = s.child({c: F})
            gen = f"for {c} in {seq}"
            if self.p(0.2):
                c2 = self.fresh("c")
                inner.names[c2] = F
                gen += f" for {c2} in {self.seq_of('f')}"
        cond = f" if {self.bexpr(inner, d - 1)}" if self.p(0.2) else ""
        elt = self.bexpr(inner, d - 1)
        if self.p(0.25):
            return f"{f}([{elt} {gen}{cond}])"
        return f"{f}({elt} {gen}{cond})"

    def expr(self, ty, s, d):
        return {F: self.fexpr, I: self.iexpr, B: self.bexpr}[ty](s, d)

    # --------------------------------------------------------------- statements

    def block(self, s, n, depth, loop=False, pred=True):
        """Lines of a block (unindented); `s` gains the block's new top-level names."""
        lines = []
        for _ in range(n):
            lines += self.stmt(s, depth, loop, pred)
        return lines

    def stmt(self, s, depth, loop, pred):
        rng = self.rng
        d = s.depth
        kinds = ["assign", "assign", "assign", "aug", "ifret", "ifelse", "unpack"]
        if depth < 2:
            kinds += ["for", "for", "try", "while"]
        if loop:
            kinds += ["brk"]
        kinds += ["assert", "raise"]
        if depth == 0 and pred:
            kinds += ["lambda"]
        k = rng.choice(kinds)
        if k == "assign":
            ty = rng.choices([F, I, B], [6, 2, 2])[0]
            name = self.fresh({F: "v", I: "n", B: "t"}[ty])
            line = f"{name} = {self.expr(ty, s, d)}"
            if depth == 0:
                s.names[name] = ty
            return [line]
        if k == "aug":
            fl = [n for n in s.of(F) if n not in ("x", "y", "z")]
            il = s.of(I)
            if fl and (not il or self.p(0.7)):
                v = rng.choice(fl)
                op = rng.choice(["+=", "-=", "*=", "/="])
                return [f"{v} {op} {self.fexpr(s, d) if self.p(0.7) else self.iexpr(s, d - 1)}"]
            if il:
                v = rng.choice(il)
                return [f"{v} {rng.choice(['+=', '-=', '*='])} {self.iexpr(s, d - 1)}"]
            return [f"{self.fresh('v')} = {self.fexpr(s, d)}"]
        if k == "unpack":
            a, b = self.fresh("v"), self.fresh("v")
            pair_h = [h for h in self.helpers if h[3] == "pair"]
            if pair_h and self.p(0.6):
                rhs = self.call_helper(s, d, rng.choice(pair_h))
            else:
                pairs = self.seq_of("p")
                if pairs and self.p(0.4):
                    rhs = f"{pairs}[{rng.randint(0, self.seqs[pairs][1] - 1)}]"
                else:
                    rhs = f"{self.fexpr(s, d - 1)}, {self.fexpr(s, d - 1)}"
            if depth == 0:
                s.names[a] = F
                s.names[b] = F
            return [f"{a}, {b} = {rhs}"]
        if k == "ifret":
            out = [f"if {self.bexpr(s, d)}:"]
            out += ["    " + l for l in self.ret(s, pred)]
            return out
        if k == "ifelse":
            # The same names get the same types on every branch.
            existing = [n for n in s.names if n not in ("x", "y", "z")] if self.p(0.5) else []
            if existing:
                name = rng.choice(existing)
                ty = s.names[name]
            else:
                ty = rng.choices([F, I, B], [6, 2, 2])[0]
                name = self.fresh({F: "v", I: "n", B: "t"}[ty])
            out = [f"if {self.bexpr(s, d)}:", f"    {name} = {self.expr(ty, s, d)}"]
            if self.p(0.3):
                out += [f"elif {self.bexpr(s, d)}:"]
                if self.p(0.3):
                    out += ["    " + l for l in self.ret(s, pred)]
                else:
                    out += [f"    {name} = {self.expr(ty, s, d)}"]
            if name in s.names or self.p(0.85):
                out += ["else:", f"    {name} = {self.expr(ty, s, d)}"]
                if depth == 0:
                    s.names[name] = ty
            return out
        if k == "for":
            return self.for_loop(s, depth, pred)
        if k == "while":
            fl = [n for n in s.of(F) if n not in ("x", "y", "z")]
            acc = rng.choice(fl) if fl and self.p(0.5) else None
            out = []
            if acc is None:
                acc = self.fresh("v")
                out.append(f"{acc} = {self.float_lit(False)}")
            j = self.fresh("n")
            inner = s.child({j: I})
            out += [f"{j} = 0", f"while {j} < {rng.randint(1, 4)}:",
                    f"    {acc} = {acc} {rng.choice(['+', '-', '*'])} {self.fexpr(inner, d - 1)}",
                    f"    {j} += 1"]
            if depth == 0:
                s.names[acc] = F
            return out
        if k == "try":
            ty = F if self.p(0.8) else I
            name = self.fresh("v" if ty == F else "n")
            risky = rng.choice([
                lambda: f"{self.fexpr(s, d)} / {self.fexpr(s, d - 1)}",
                lambda: f"{self.m(rng.choice(['sqrt', 'log', 'acos']))}({self.fexpr(s, d)})",
                lambda: f"{self.fexpr(s, d)} % {self.fexpr(s, d - 1)}",
                lambda: f"{self.m('exp')}({self.fexpr(s, d)})",
                lambda: f"abs({self.fexpr(s, d)}) ** {self.fexpr(s, d - 1)}",
                lambda: self.fexpr(s, d),
            ])() if ty == F else rng.choice([
                lambda: f"int({self.fexpr(s, d)})",
                lambda: f"round({self.fexpr(s, d)})",
                lambda: f"{self.iexpr(s, d)} // {self.iexpr(s, d - 1)}",
                lambda: f"{self.m('floor')}({self.fexpr(s, d)})",
            ])()
            out = ["try:", f"    {name} = {risky}"]
            for h in rng.sample(HANDLERS, rng.choice([1, 1, 2])):
                out += [f"except {h}:"]
                if self.p(0.15):
                    out += ["    " + l for l in self.ret(s, pred)]
                else:
                    out += [f"    {name} = {self.expr(ty, s, d - 1)}"]
            if depth == 0:
                s.names[name] = ty
            return out
        if k == "lambda":
            name = self.fresh("f")
            t = self.fresh("t")
            inner = s.child({t: F})
            body = self.fexpr(inner, 2)
            if t not in body:
                body = f"({body} + {t})"
            self.lambdas.append(name)
            return [f"{name} = lambda {t}: {body}"]
        if k == "brk":
            return [f"if {self.bexpr(s, d)}:", f"    {rng.choice(['break', 'continue'])}"]
        if k == "assert":
            if self.p(0.7):
                return []
            msg = ', "out of range"' if self.p(0.3) else ""
            return [f"assert {self.bexpr(s, d)}{msg}"]
        if k == "raise":
            if self.p(0.7):
                return []
            exc = rng.choice(["ValueError", "ZeroDivisionError", "OverflowError", "TypeError"])
            return [f"if {self.bexpr(s, d)}:", f"    raise {exc}('no')"]
        raise AssertionError(k)

    def for_loop(self, s, depth, pred):
        rng = self.rng
        d = s.depth
        out = []
        fl = [n for n in s.of(F) if n not in ("x", "y", "z")]
        acc = rng.choice(fl) if fl and self.p(0.4) else None
        if acc is None:
            acc = self.fresh("v")
            out.append(f"{acc} = {self.float_lit(False)}")
            if depth == 0:
                s.names[acc] = F
        r = rng.random()
        seq = self.seq_of("f")
        pairs = self.seq_of("p")
        if r < 0.35 or not (seq or pairs):
            i = self.fresh("i")
            args = rng.choice([f"{rng.randint(1, 5)}", f"1, {rng.randint(2, 5)}",
                               f"{rng.randint(4, 6)}, 0, -{rng.randint(1, 2)}"])
            if seq and self.p(0.3):
                args = f"len({seq})"
            head = f"for {i} in range({args}):"
            inner = s.child({i: I})
        elif r < 0.65 and seq:
            c = self.fresh("c")
            head = f"for {c} in {seq}:"
            inner = s.child({c: F})
        elif r < 0.8 and seq:
            i, c = self.fresh("i"), self.fresh("c")
            head = f"for {i}, {c} in enumerate({seq}):"
            inner = s.child({i: I, c: F})
        elif pairs:
            a, b = self.fresh("a"), self.fresh("b")
            head = f"for {a}, {b} in {pairs}:"
            inner = s.child({a: F, b: F})
        else:
            a, b = self.fresh("a"), self.fresh("b")
            other = self.seq_of("f")
            head = f"for {a}, {b} in zip({seq}, {other}):"
            inner = s.child({a: F, b: F})
        inner.names[acc] = F
        body = []
        r = rng.random()
        if r < 0.5:
            body.append(f"{acc} {rng.choice(['+=', '-=', '*=', '+='])} {self.fexpr(inner, d - 1)}")
        elif r < 0.75:
            body.append(f"{acc} = {rng.choice(['max', 'min'])}({acc}, {self.fexpr(inner, d - 1)})")
        else:
            body.append(f"{acc} = {self.fexpr(inner, d - 1)}")
        if self.p(0.35):
            pos = rng.randint(0, len(body))
            body.insert(pos, f"if {self.bexpr(inner, d - 1)}:")
            body.insert(pos + 1, "    " + rng.choice(["break", "continue"]))
        if self.p(0.3):
            body += [f"if {self.bexpr(inner, d - 1)}:"] + ["    " + l for l in self.ret(inner, pred)]
        if self.p(0.2):
            body += self.block(inner, 1, depth + 1, loop=True, pred=pred)
        out.append(head)
        out += ["    " + l for l in body]
        if self.p(0.1):
            out += ["else:", f"    {acc} = {acc} + {self.float_lit(False)}"]
        return out

    def ret(self, s, pred):
        """A return statement of the function being written."""
        if not pred:
            if self.ret_ty == B:
                return [f"return {self.bexpr(s, 1)}"]
            if self.ret_ty == "pair":
                return [f"return {self.fexpr(s, 1)}, {self.fexpr(s, 1)}"]
            return [f"return {self.fexpr(s, s.depth)}"]
        if self.non_bool and self.p(0.25):
            return [self.rng.choice([
                f"return {self.bexpr(s, 1)} and {self.fexpr(s, 1)}",
                "return None",
                f"return {self.iexpr(s, 1)}",
                f"return {self.bexpr(s, 1)} or {self.iexpr(s, 1)}",
                f"return (True if {self.bexpr(s, 1)} else 1)",
            ])]
        if self.p(0.3):
            return [f"return {self.rng.choice(['True', 'False'])}"]
        return [f"return {self.bexpr(s, s.depth)}"]

    # ----------------------------------------------------------------- helpers

    def make_helper(self):
        rng = self.rng
        name = self.fresh("h")
        n = rng.randint(1, 3)
        params = [f"{p}{self.counter}" for p in "abc"[:n]]
        defaults = [None] * n
        if n > 1 and self.p(0.4):
            defaults[-1] = self.float_lit(False)
        ret = rng.choices([F, B, "pair"], [5, 3, 1])[0]
        self.ret_ty = ret
        s = Scope({p: F for p in params}, self.seqs, 2)
        body = self.block(s, rng.randint(0, 2), 0, pred=False)
        if ret == F:
            if self.p(0.4):
                body += [f"if {self.bexpr(s, 1)}:", f"    return {self.fexpr(s, 2)}"]
            body.append(f"return {self.fexpr(s, 2)}")
        elif ret == B:
            if self.p(0.4):
                body += [f"if {self.bexpr(s, 1)}:", f"    return {self.bexpr(s, 1)}"]
            body.append(f"return {self.bexpr(s, 2)}")
        else:
            body.append(f"return {self.fexpr(s, 2)}, {self.fexpr(s, 1)}")
        sig = ", ".join(p if dft is None else f"{p}={dft}" for p, dft in zip(params, defaults))
        lines = [f"def {name}({sig}):"] + ["    " + l for l in body]
        self.helpers.append((name, params, defaults, ret))
        return lines

    def recursive_helper(self):
        """Recursion whose depth the lowering decides at compile time."""
        name = self.fresh("r")
        lines = [
            f"def {name}(b, k):",
            "    if k <= 0:",
            "        return 1.0",
            f"    return b * {name}(b, k - 1)",
        ]
        self.helpers.append((name, ["b", "k"], [None, None], "rec"))
        return lines

    # ------------------------------------------------------------------ program

    def program(self):
        self.make_consts()
        defs = []
        for _ in range(self.rng.choices([0, 1, 2, 3], [3, 4, 2, 1])[0]):
            defs += self.make_helper() + [""]
        rec = None
        if self.p(0.08):
            defs += self.recursive_helper() + [""]
            rec = self.helpers[-1][0]
        self.ret_ty = B
        obj = self.rng.choice(["zone", "box", "cup", "lamp", "pet", "wall", "stove"])
        s = Scope({"x": F, "y": F, "z": F}, self.seqs, self.rng.choice([2, 3, 3, 4]))
        body = []
        if rec:
            v = self.fresh("v")
            body.append(f"{v} = {rec}({self.fexpr(s, 1)}, {self.rng.randint(0, 4)})")
            s.names[v] = F
        body += self.block(s, self.rng.randint(1, 5), 0)
        if not (self.non_bool and self.p(0.2)):
            body.append(f"return {self.bexpr(s, s.depth)}")
        head = []
        if self.used_math or True:
            if self.style == "alias":
                head.append("import math as m")
            elif self.style == "from":
                names = sorted(self.used_math) or ["sqrt"]
                head.append(f"from math import {', '.join(names)}")
            else:
                head.append("import math")
        lines = head + [""]
        for name, (_, src) in self.consts.items():
            lines.append(f"{name} = {src}")
        lines += [""] + defs
        lines.append(f"def is_in_constraints_{obj}(x, y, z):")
        lines += ["    " + l for l in body]
        return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- points

EDGE = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324, 2.2250738585072014e-308,
        1e308, -1e308, 1.7976931348623157e308, 2.0 ** 53 - 1, 2.0 ** 53, 2.0 ** 53 + 2,
        -(2.0 ** 53), 2.0 ** 63, 2.0 ** 64, 1e20, -1e20, 0.5, -0.5, 1.5, 2.5, -2.5, 1.0, -1.0,
        0.49999999999999994, 1e-300]
if "round_just_above_half" not in EXCLUDE:
    EDGE.append(0.5000000000000001)


def constants(src):
    """The numbers a program holds: literals and its module's values."""
    out = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            out.add(float(node.value) if abs(node.value) < 1e300 or type(node.value) is float
                    else math.inf)
    g = {"__name__": "predicate"}
    try:
        exec(compile(src, "<constants>", "exec"), g)
    except Exception:
        pass

    def walk(v):
        if type(v) in (int, float):
            try:
                out.add(float(v))
            except OverflowError:
                pass
        elif isinstance(v, (tuple, list)):
            for i in v:
                walk(i)

    for v in g.values():
        walk(v)
    if "round_just_above_half" in EXCLUDE:
        out.discard(0.5000000000000001)
    return sorted((v for v in out if not math.isnan(v)), key=lambda v: (v, math.copysign(1, v)))


def make_points(rng, consts, scale):
    finite = [c for c in consts if math.isfinite(c)] or [0.0]
    near = []
    for c in finite:
        if abs(c) < 1e300:
            near += [c, -c, math.nextafter(c, math.inf), math.nextafter(c, -math.inf)]
    if "round_just_above_half" in EXCLUDE:
        near = [v for v in near if v != 0.5000000000000001]
    pool = EDGE + near

    def coord(kind):
        if kind == 0:
            return rng.uniform(-1.5 * scale, 1.5 * scale)
        if kind == 1:
            return rng.uniform(-0.1, 0.1) * scale
        if kind == 2:
            return round(rng.uniform(-1.5, 1.5) * 8) / 8 * scale
        if kind == 3:
            return rng.choice(near or finite)
        return rng.choice(pool)

    pts = [(v, v, v) for v in EDGE]
    for _ in range(60):
        pts.append(tuple(coord(4 if rng.random() < 0.5 else rng.randint(0, 3)) for _ in range(3)))
    for _ in range(240):
        k = rng.choices([0, 1, 2, 3, 4], [10, 2, 3, 3, 1])[0]
        pts.append(tuple(coord(k if rng.random() < 0.8 else rng.randint(0, 4)) for _ in range(3)))
    return pts


def make_boxes(rng, consts, scale):
    finite = [c for c in consts if math.isfinite(c) and abs(c) < 1e6] or [0.0]

    def centre():
        r = rng.random()
        if r < 0.5:
            return rng.uniform(-1.5 * scale, 1.5 * scale)
        if r < 0.8:
            return rng.choice(finite)
        return rng.choice([0.0, -0.0, 0.5, 1.0, -1.0])

    def axis():
        k = rng.choices(["small", "large", "point", "lo_inf", "hi_inf", "all", "zero", "huge",
                         "tiny"], [8, 4, 3, 1, 1, 1, 2, 1, 1])[0]
        if k == "small":
            c = centre()
            w = scale * 10 ** rng.uniform(-4, -0.5)
            return (c - w * rng.random(), c + w * rng.random())
        if k == "large":
            c = centre()
            w = scale * 10 ** rng.uniform(0, 1)
            return (c - w, c + w * rng.random())
        if k == "point":
            v = rng.choice([centre(), 0.0, -0.0, rng.choice(finite)])
            return (v, v)
        if k == "lo_inf":
            return (-math.inf, centre())
        if k == "hi_inf":
            return (centre(), math.inf)
        if k == "all":
            return (-math.inf, math.inf)
        if k == "zero":
            return rng.choice([(-0.0, 0.0), (0.0, 0.0), (-0.0, -0.0), (-0.0, 1.0), (-1.0, 0.0),
                               (0.0, 5e-324), (-5e-324, 0.0), (-0.0, scale)])
        if k == "huge":
            return rng.choice([(-1e308, 1e308), (1e308, math.inf), (-math.inf, -1e308),
                               (2.0 ** 53, 2.0 ** 64), (-1.7976931348623157e308, 0.0)])
        return rng.choice([(5e-324, 2.2250738585072014e-308), (-1e-300, 1e-300), (1e-9, 1e-6)])

    boxes = []
    for _ in range(44):
        b = []
        r = rng.random()
        for _a in range(3):
            b += list(axis()) if r > 0.25 or _a == 0 else list(axis())
        boxes.append(b)
    # A whole box around a point of the program's, in one size per box.
    for _ in range(6):
        w = scale * 10 ** rng.uniform(-3, 0)
        c = [centre() for _ in range(3)]
        boxes.append([c[0] - w, c[0] + w, c[1] - w, c[1] + w, c[2] - w, c[2] + w])
    return boxes


def box_samples(rng, b, consts, scale):
    """Points of the closed box: corners, centre, random ones, and its special values."""
    axes = [(b[0], b[1]), (b[2], b[3]), (b[4], b[5])]

    def inner(lo, hi):
        if lo == hi:
            return lo
        if math.isinf(lo) and math.isinf(hi):
            return rng.choice([rng.uniform(-10, 10) * scale, -1e308, 1e308, 0.0])
        if math.isinf(lo):
            return hi - abs(hi) * rng.random() - scale * 10 ** rng.uniform(-2, 3)
        if math.isinf(hi):
            return lo + abs(lo) * rng.random() + scale * 10 ** rng.uniform(-2, 3)
        v = lo + (hi - lo) * rng.random()
        if not math.isfinite(v):
            v = lo / 2 + hi / 2
        return min(max(v, lo), hi)

    def mid(lo, hi):
        if math.isinf(lo) and math.isinf(hi):
            return 0.0
        if math.isinf(lo) or math.isinf(hi):
            return inner(lo, hi)
        v = lo / 2 + hi / 2
        return min(max(v, lo), hi)

    pts = []
    for cx in axes[0]:
        for cy in axes[1]:
            for cz in axes[2]:
                pts.append((cx, cy, cz))
    pts.append(tuple(mid(*a) for a in axes))
    for _ in range(10):
        pts.append(tuple(inner(*a) for a in axes))
    # Per axis, the values a rounding or sign slip would show at.
    for k, (lo, hi) in enumerate(axes):
        special = []
        if lo <= 0.0 <= hi:
            special += [0.0, -0.0]
        if math.isinf(lo):
            special.append(-math.inf)
        if math.isinf(hi):
            special.append(math.inf)
        for c in consts:
            if lo <= c <= hi and len(special) < 8:
                special.append(c)
        for v in [5e-324, -5e-324, 1e308, -1e308, 2.0 ** 53, 0.5, -0.5, 1.0, -1.0]:
            if lo <= v <= hi and rng.random() < 0.3:
                special.append(v)
        for v in special:
            p = [mid(*a) if rng.random() < 0.5 else inner(*a) for a in axes]
            p[k] = v
            pts.append(tuple(p))
    # Each sample lies in the box (mixing coordinates of corners keeps that).
    for p in pts:
        for (lo, hi), v in zip(axes, p):
            assert lo <= v <= hi, (b, p)
    return pts


# -------------------------------------------------------------------- CPython

def answer(pred, p):
    # Three float objects of their own, as the guest makes them (`in` tests identity).
    p = struct.unpack("<3d", struct.pack("<3d", *p))
    try:
        v = pred(*p)
    except Exception as e:  # what the guest reports: any Exception is an error verdict
        return 2, type(e).__name__
    return ((1 if v else 0) if type(v) is bool else 3), "-"


# Functions whose last bit is the platform libm's (sqrt, fsum, hypot, floor... are exact
# or CPython's own algorithms, the same in stpr).
LIBM = {"exp", "expm1", "exp2", "log", "log2", "log10", "log1p", "pow", "sin", "cos",
        "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh",
        "atanh", "erf", "erfc", "gamma", "lgamma", "cbrt"}


class Wiggle(ast.NodeTransformer):
    """Wraps every libm result (a LIBM call, a `**`) in `__wig__(site, ...)` and sends
    `copysign` to `__csign__`."""

    def __init__(self):
        self.sites = 0

    def wrap(self, node):
        self.sites += 1
        site = ast.Constant(self.sites)
        return ast.copy_location(ast.Call(ast.Name("__wig__", ast.Load()), [site, node], []), node)

    def visit_Call(self, node):
        self.generic_visit(node)
        f = node.func
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
        if name == "copysign":
            self.sites += 1
            node.func = ast.copy_location(ast.Name("__csign__", ast.Load()), f)
            return node
        return self.wrap(node) if name in LIBM else node

    def visit_BinOp(self, node):
        self.generic_visit(node)
        return self.wrap(node) if isinstance(node.op, ast.Pow) else node

    def visit_AugAssign(self, node):
        self.generic_visit(node)
        if isinstance(node.op, ast.Pow) and isinstance(node.target, ast.Name):
            value = ast.BinOp(ast.Name(node.target.id, ast.Load()), ast.Pow(), node.value)
            return ast.copy_location(ast.Assign([node.target], self.wrap(value)), node)
        return node


# Patterns of what the platform decides at each libm call site: one ulp up (True), down
# (False) or exact (None). A chaotic program (tan of a pow near 1e100) turns one ulp of
# one call into any answer, so every site is also moved alone.
def platform_modes(sites):
    modes = [lambda site: True, lambda site: False,
             lambda site: site % 2 == 0, lambda site: site % 2 == 1]
    for k in range(8):
        modes.append((lambda k: lambda site: random.Random(f"wig:{k}:{site}").choice(
            [True, False, None, None]))(k))
    for s in range(1, sites + 1):
        for way in (True, False):
            modes.append((lambda s, way: lambda site: way if site == s else None)(s, way))
    return modes


def platform_variants(src, name):
    """The predicate under each platform pattern, and with copysign reading NaN signs the
    other way (none: it calls no libm function and no copysign)."""
    w = Wiggle()
    code = compile(ast.fix_missing_locations(w.visit(ast.parse(src))), name, "exec")
    if not w.sites:
        return []

    def exact(site, v):
        return v

    def flipped(a, b):
        return -math.copysign(a, b) if math.isnan(b) else math.copysign(a, b)

    out = [load_code(code, {"__wig__": exact, "__csign__": flipped})]
    for up in platform_modes(w.sites):
        def wig(site, v, up=up):
            way = up(site)
            if way is not None and type(v) is float and math.isfinite(v) and v != 0.0:
                return math.nextafter(v, math.inf if way else -math.inf)
            return v

        out.append(load_code(code, {"__wig__": wig, "__csign__": math.copysign}))
    return out


def platform_decides(out, name, ks):
    src = open(os.path.join(out, name + ".py")).read()
    raw = open(os.path.join(out, name + ".pts"), "rb").read()
    pts = [struct.unpack_from("<3d", raw, 24 * k) for k in ks]
    pred = load(src, name + ".py")
    want = [answer(pred, p) for p in pts]
    decided = [0] * len(pts)
    for other in platform_variants(src, name + ".py"):
        for j, p in enumerate(pts):
            if not decided[j] and answer(other, p) != want[j]:
                decided[j] = 1
    return decided


def load(src, name):
    return load_code(compile(src, name, "exec"), {})


def load_code(code, extra):
    g = {"__name__": "predicate", **extra}
    exec(code, g)
    preds = sorted(k for k, v in g.items() if k.startswith("is_in_constraints_") and callable(v))
    return g[preds[0]]


def generate(seed, i):
    """Program i of the seed: drawn again while it answers the same everywhere."""
    tries = 0
    while True:
        rng = random.Random(f"prog:{seed}:{i}:{tries}")
        src = Prog(rng).program()
        tries += 1
        try:
            pred = load(src, f"p{i:04}.py")
        except Exception:
            continue
        prng = random.Random(f"probe:{seed}:{i}")
        codes = set()
        for _ in range(120):
            p = tuple(prng.uniform(-3, 3) * rng.choice([1, 10]) for _ in range(3))
            codes.add(answer(pred, p)[0])
        if len(codes) > 1 or tries >= 8:
            return src, len(codes) > 1


def write_program(out, name, src, seed):
    rng = random.Random(f"points:{seed}:{name}:{src}")
    consts = constants(src)
    finite = [abs(c) for c in consts if math.isfinite(c) and 0 < abs(c) < 1e6]
    scale = min(max(max(finite, default=1.0), 1.0), 1000.0)
    pts = make_points(rng, consts, scale)
    boxes = make_boxes(rng, consts, scale)
    samples, spans = [], []
    for b in boxes:
        sp = box_samples(rng, b, consts, scale)
        spans.append((len(samples), len(sp)))
        samples += sp
    every = pts + samples
    pred = load(src, os.path.join(out, name + ".py"))
    codes, excs = bytearray(), []
    for p in every:
        c, e = answer(pred, p)
        codes.append(c)
        excs.append(e)
    with open(os.path.join(out, name + ".py"), "w") as f:
        f.write(src)
    with open(os.path.join(out, name + ".pts"), "wb") as f:
        f.write(b"".join(struct.pack("<3d", *p) for p in every))
    with open(os.path.join(out, name + ".box"), "wb") as f:
        f.write(b"".join(struct.pack("<6d", *b) for b in boxes))
    with open(os.path.join(out, name + ".meta"), "w") as f:
        f.write(f"points {len(pts)}\n" + "".join(f"{a} {n}\n" for a, n in spans))
    with open(os.path.join(out, name + ".cpy"), "wb") as f:
        f.write(bytes(codes))
    with open(os.path.join(out, name + ".exc"), "w") as f:
        f.write("\n".join(excs) + "\n")
    return codes


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--start", type=int, default=0, help="the first program's index")
    ap.add_argument("--out", required=True)
    ap.add_argument("--sources", help="a directory of .py programs to use instead")
    ap.add_argument("--platform", help="a program of --out whose --points to check")
    ap.add_argument("--points", default="", help="point indices, comma-separated")
    a = ap.parse_args()
    if a.platform:
        ks = [int(k) for k in a.points.split(",") if k]
        print(" ".join(str(d) for d in platform_decides(a.out, a.platform, ks)))
        return 0
    os.makedirs(a.out, exist_ok=True)
    names, trivial = [], 0
    if a.sources:
        for f in sorted(os.listdir(a.sources)):
            if f.endswith(".py"):
                name = f[:-3]
                write_program(a.out, name, open(os.path.join(a.sources, f)).read(), a.seed)
                names.append(name)
    else:
        for i in range(a.start, a.start + a.count):
            name = f"p{i:04}"
            src, decided = generate(a.seed, i)
            trivial += not decided
            write_program(a.out, name, src, a.seed)
            names.append(name)
    with open(os.path.join(a.out, "manifest"), "w") as f:
        f.write("".join(n + "\n" for n in names))
    print(f"{len(names)} programs, {trivial} with one answer on the probe points")


if __name__ == "__main__":
    sys.exit(main())
