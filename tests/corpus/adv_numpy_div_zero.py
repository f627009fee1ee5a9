# expect: compiled
import math
import numpy as np


def is_in_constraints_nz(x, y, z):
    d = np.float64(int(y))               # 0.0 for -1 < y < 1
    try:
        q = np.float64(x) / d            # numpy: inf or nan and a warning, no exception
        q2 = 1.0 / d                     # float / float64: numpy's reflected division
        hit = False
    except ZeroDivisionError:
        q, q2 = np.float64(0.0), np.float64(0.0)
        hit = True
    try:
        s = math.sqrt(np.float64(x) - 1.0)   # math.sqrt of a negative float64: ValueError
    except ValueError:
        s = -1.0
    p = np.float64(z) ** 400                 # float64 overflow: inf, no OverflowError
    return bool(q > 2.0) or hit or bool(q2 < -5.0) or (s > 1.0 and bool(p > 1e300))
