# expect: compiled
import math


def is_in_constraints_mp(x, y, z):
    # math.pow: 0.0 to a negative finite power and negative ** fractional are
    # ValueError; overflow is OverflowError; 0.0 ** -inf is inf without error.
    try:
        a = math.pow(min(x, 0.0) * 0.0, y)
        b = math.pow(x, y * 0.5)
        c = math.pow(abs(x) * 1e200, 2.0 + z)
        d = math.pow(0.0, -math.inf) + math.trunc(True) + math.ceil(-3)
    except ValueError:
        return y < 0.0
    except OverflowError:
        return z > 1.0
    return a + b < c + d
