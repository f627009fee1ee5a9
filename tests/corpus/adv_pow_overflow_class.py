# expect: compiled
import math


def is_in_constraints_pw(x, y, z):
    # math.pow of finite operands whose result overflows raises OverflowError (a
    # "math range error"), not ValueError; only a zero base with a negative exponent
    # is a ValueError ("math domain error").
    try:
        p = math.pow(y, 600)
    except ValueError:
        return x < -3.0
    except OverflowError:
        return x > 0.0
    try:
        q = math.pow(x, -300)
    except OverflowError:
        q = -1.0
    except ValueError:
        q = -2.0
    return p > 1e100 or q < -1.5 or (q < 0.0 and z > 0.0)
