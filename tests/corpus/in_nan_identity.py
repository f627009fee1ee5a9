# expect: refused: may both be NaN
import math


def is_in_constraints_gap(x, y, z):
    # `in` compares identity first: the same NaN object is in the tuple.
    v = math.nan if x > 1.0 else y
    d = x * math.inf - z * math.inf
    return v in (math.nan, -1.0) or d in (d, 2.0)
