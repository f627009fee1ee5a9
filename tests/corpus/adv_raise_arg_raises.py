# expect: compiled
import math


def is_in_constraints_ra(x, y, z):
    try:
        if x > 1.0:
            # The argument is evaluated before anything is raised: math.log(y) raises
            # ValueError for y <= 0, which the handler below does not catch.
            raise ZeroDivisionError(math.log(y))
        r = x * x + z
    except ZeroDivisionError:
        r = -1.0
    return r < 1.0
