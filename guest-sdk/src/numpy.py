# The small numpy of stpr's guest: the scalar subset constraint predicates use
# (README, "numpy"), with numpy's rules where they differ from Python's:
#   * float64 arithmetic is IEEE: x / 0 is inf or nan, np.sqrt(-1) is nan, an
#     overflowing ** is inf; nothing raises (numpy warns, this module is silent);
#   * a comparison with a float64 gives a numpy bool (np.bool_), which is not a
#     Python bool: a predicate that returns one has not returned True or False;
#   * np.array of a short sequence of numbers is a float64 vector.
# The compiled tier implements the same rules (lower/src/builtins.rs, func.rs); the
# math behind both is stpr_ir::mathlib, reached here through _stpr_np (guest-sdk
# src/numpy.rs). Anything else numpy has is absent: a clear AttributeError.
import _stpr_np as _n

pi = 3.141592653589793
e = 2.718281828459045
inf = float("inf")
nan = float("nan")
_D2R = pi / 180.0
_R2D = 180.0 / pi


# What float64 arithmetic takes on the other side (bools are ints).
_NUM = (float, int)


class bool_:
    __slots__ = ("_v",)

    def __init__(self, v=False):
        self._v = bool(v)

    def __bool__(self):
        return self._v

    def __and__(self, o):
        if isinstance(o, (bool_, bool)):
            return True_ if self._v and o else False_
        return NotImplemented

    __rand__ = __and__

    def __or__(self, o):
        if isinstance(o, (bool_, bool)):
            return True_ if self._v or o else False_
        return NotImplemented

    __ror__ = __or__

    def __invert__(self):
        return False_ if self._v else True_

    def __eq__(self, o):
        if isinstance(o, (bool_, bool)):
            return True_ if self._v == bool(o) else False_
        return NotImplemented

    def __ne__(self, o):
        if isinstance(o, (bool_, bool)):
            return True_ if self._v != bool(o) else False_
        return NotImplemented

    def __hash__(self):
        return hash(self._v)

    def __int__(self):
        return int(self._v)

    def __repr__(self):
        return "np.True_" if self._v else "np.False_"


True_ = bool_(True)
False_ = bool_(False)


# Each operator is one native float operation (or one _stpr_np call) and one float64
# made from its result: the interpreted tier pays per Python-level call.
class float64(float):
    __slots__ = ()

    def __add__(a, b):
        return float64(float.__add__(a, b)) if isinstance(b, _NUM) else NotImplemented

    def __radd__(a, b):
        return float64(float.__radd__(a, b)) if isinstance(b, _NUM) else NotImplemented

    def __sub__(a, b):
        return float64(float.__sub__(a, b)) if isinstance(b, _NUM) else NotImplemented

    def __rsub__(a, b):
        return float64(float.__rsub__(a, b)) if isinstance(b, _NUM) else NotImplemented

    def __mul__(a, b):
        return float64(float.__mul__(a, b)) if isinstance(b, _NUM) else NotImplemented

    def __rmul__(a, b):
        return float64(float.__rmul__(a, b)) if isinstance(b, _NUM) else NotImplemented

    def __truediv__(a, b):
        return float64(_n.divide(a, b)) if isinstance(b, _NUM) else NotImplemented

    def __rtruediv__(a, b):
        return float64(_n.divide(b, a)) if isinstance(b, _NUM) else NotImplemented

    def __pow__(a, b, m=None):
        if m is None and isinstance(b, _NUM):
            return float64(_n.power(a, b))
        return NotImplemented

    def __rpow__(a, b, m=None):
        if m is None and isinstance(b, _NUM):
            return float64(_n.power(b, a))
        return NotImplemented

    def __neg__(a):
        return float64(float.__neg__(a))

    def __pos__(a):
        return a

    def __abs__(a):
        return float64(float.__abs__(a))

    def __lt__(a, b):
        r = float.__lt__(a, b)
        return r if r is NotImplemented else (True_ if r else False_)

    def __le__(a, b):
        r = float.__le__(a, b)
        return r if r is NotImplemented else (True_ if r else False_)

    def __gt__(a, b):
        r = float.__gt__(a, b)
        return r if r is NotImplemented else (True_ if r else False_)

    def __ge__(a, b):
        r = float.__ge__(a, b)
        return r if r is NotImplemented else (True_ if r else False_)

    def __eq__(a, b):
        r = float.__eq__(a, b)
        return r if r is NotImplemented else (True_ if r else False_)

    def __ne__(a, b):
        r = float.__ne__(a, b)
        return r if r is NotImplemented else (True_ if r else False_)

    __hash__ = float.__hash__

    def __repr__(a):
        return "np.float64(" + float.__repr__(a) + ")"

    def __str__(a):
        return float.__repr__(a)


def _scalar(v):
    """A numpy function's scalar argument as float64 (ints and bools convert)."""
    if isinstance(v, _NUM):
        return float64(v)
    raise TypeError("stpr's numpy takes numbers here, not " + type(v).__name__)


class ndarray:
    """A 1-D float64 vector (numpy's ndarray, for the few operations predicates use)."""

    __slots__ = ("_v",)

    def __init__(self, items):
        self._v = tuple(items)

    def __len__(self):
        return len(self._v)

    def __iter__(self):
        return iter(self._v)

    def __getitem__(self, k):
        if not isinstance(k, int) or isinstance(k, bool):
            raise IndexError("stpr's numpy arrays take int indices only")
        return self._v[k]

    def _zip(self, b, f):
        if isinstance(b, ndarray):
            if len(b._v) != len(self._v):
                raise ValueError(
                    "operands could not be broadcast together with shapes (%d,) (%d,)"
                    % (len(self._v), len(b._v))
                )
            return ndarray([f(p, q) for p, q in zip(self._v, b._v)])
        if not isinstance(b, _NUM):
            return NotImplemented
        q = float64(b)
        return ndarray([f(p, q) for p in self._v])

    def _rzip(self, b, f):
        if not isinstance(b, _NUM):
            return NotImplemented
        q = float64(b)
        return ndarray([f(q, p) for p in self._v])

    def __add__(a, b):
        return a._zip(b, float64.__add__)

    def __radd__(a, b):
        return a._rzip(b, float64.__add__)

    def __sub__(a, b):
        return a._zip(b, float64.__sub__)

    def __rsub__(a, b):
        return a._rzip(b, float64.__sub__)

    def __mul__(a, b):
        return a._zip(b, float64.__mul__)

    def __rmul__(a, b):
        return a._rzip(b, float64.__mul__)

    def __truediv__(a, b):
        return a._zip(b, float64.__truediv__)

    def __rtruediv__(a, b):
        return a._rzip(b, float64.__truediv__)

    def __pow__(a, b, m=None):
        return NotImplemented if m is not None else a._zip(b, float64.__pow__)

    def __rpow__(a, b, m=None):
        return NotImplemented if m is not None else a._rzip(b, float64.__pow__)

    def __neg__(a):
        return ndarray(-p for p in a._v)

    def __pos__(a):
        return a

    def __abs__(a):
        return ndarray(float64.__abs__(p) for p in a._v)

    def __bool__(self):
        raise ValueError(
            "The truth value of an array with more than one element is ambiguous"
        )

    def _no_compare(self, other):
        raise TypeError("stpr's numpy does not compare arrays; compare their items")

    __lt__ = __le__ = __gt__ = __ge__ = __eq__ = __ne__ = _no_compare
    __hash__ = None

    def dot(self, other):
        return dot(self, other)

    def __repr__(self):
        return "array([" + ", ".join(float.__repr__(p) for p in self._v) + "])"


def array(seq, dtype=None):
    if dtype is not None and dtype is not float and dtype is not float64:
        raise TypeError("stpr's numpy arrays are float64 only")
    if isinstance(seq, ndarray):
        return ndarray(seq._v)
    if not isinstance(seq, (tuple, list)):
        raise TypeError("stpr's numpy makes arrays of a list or tuple of numbers only")
    return ndarray(_scalar(v) for v in seq)


asarray = array


def _elementwise(f):
    def g(x):
        if isinstance(x, _NUM):
            return float64(f(x))
        if isinstance(x, (ndarray, tuple, list)):
            return ndarray([float64(f(_scalar(v))) for v in x])
        return float64(f(_scalar(x)))

    return g


sqrt = _elementwise(_n.sqrt)
absolute = fabs = abs = _elementwise(_n.fabs)
square = _elementwise(lambda v: float(v) * float(v))
exp = _elementwise(_n.exp)
log = _elementwise(_n.log)
log2 = _elementwise(_n.log2)
log10 = _elementwise(_n.log10)
sin = _elementwise(_n.sin)
cos = _elementwise(_n.cos)
tan = _elementwise(_n.tan)
arcsin = _elementwise(_n.asin)
arccos = _elementwise(_n.acos)
arctan = _elementwise(_n.atan)
deg2rad = radians = _elementwise(lambda v: v * _D2R)
rad2deg = degrees = _elementwise(lambda v: v * _R2D)


def _max(p, q):
    # numpy's maximum: NaN wins from either side.
    return p if (p >= q or p != p) else q


def _min(p, q):
    return p if (p <= q or p != p) else q


def hypot(a, b):
    return float64(_n.hypot(float(_scalar(a)), float(_scalar(b))))


def arctan2(y, x):
    return float64(_n.atan2(float(_scalar(y)), float(_scalar(x))))


def maximum(a, b):
    return float64(_max(float(_scalar(a)), float(_scalar(b))))


def minimum(a, b):
    return float64(_min(float(_scalar(a)), float(_scalar(b))))


def clip(x, lo, hi):
    lo, hi = float(_scalar(lo)), float(_scalar(hi))
    if isinstance(x, (ndarray, tuple, list)):
        return ndarray(float64(_min(_max(float(_scalar(v)), lo), hi)) for v in x)
    return float64(_min(_max(float(_scalar(x)), lo), hi))


def _vec(a):
    if isinstance(a, ndarray):
        return a._v
    if isinstance(a, (tuple, list)):
        return tuple(_scalar(v) for v in a)
    raise TypeError("stpr's numpy: dot and norm take vectors, not " + type(a).__name__)


def dot(a, b):
    p, q = _vec(a), _vec(b)
    if len(p) != len(q):
        raise ValueError("shapes (%d,) and (%d,) not aligned" % (len(p), len(q)))
    # Products summed left to right, as numpy does for short vectors.
    acc = float(p[0]) * float(q[0]) if p else 0.0
    for i in range(1, len(p)):
        acc = acc + float(p[i]) * float(q[i])
    return float64(acc)


def _norm(v):
    return float64(_n.sqrt(float(dot(v, v))))


_SUBSET = (
    "pi e inf nan float64 bool_ array asarray dot linalg.norm sqrt abs absolute fabs "
    "square exp log log2 log10 sin cos tan arcsin arccos arctan arctan2 hypot "
    "deg2rad rad2deg radians degrees minimum maximum clip"
)


def __getattr__(name):
    # What a repair turn shows the model: what is missing and what there is.
    raise AttributeError(
        "module 'numpy' has no attribute '%s': the sandbox has a small numpy "
        "(scalars and short vectors): %s" % (name, _SUBSET)
    )
