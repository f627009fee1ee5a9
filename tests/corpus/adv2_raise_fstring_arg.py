# expect: compiled
import math


def is_in_constraints_rf(x, y, z):
    try:
        if x > 0.5:
            # The f-string is built before anything is raised: 1 / y raises a
            # ZeroDivisionError at y == 0, which the handler below does not catch.
            raise ValueError(f"bad point {x:.3f}, {1 / y}")
        if z > 2.0:
            assert y < 1.0, f"y is {math.log(y):8.2e}"
        r = x - y
    except ValueError:
        r = 10.0
    except AssertionError:
        r = -10.0
    return r > 0.0
