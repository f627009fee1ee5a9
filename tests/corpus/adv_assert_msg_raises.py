# expect: compiled
import math


def is_in_constraints_am(x, y, z):
    try:
        # The message is evaluated only when the assertion fails, and it can raise:
        # then the ValueError replaces the AssertionError and is not caught here.
        assert x < 2.0, math.sqrt(y)
        ok = x > -2.0
    except AssertionError:
        ok = z > 0.0
    return ok
