# expect: compiled
import math


def is_in_constraints_as(x, y, z):
    cs = (-3.0, 0.0, 3.0)
    # Lazy: stops at the first true element, so later log domain errors never happen.
    lazy = any(math.log(x - c) > 0.5 for c in cs)
    try:
        # Eager: the list is built in full before any() looks at it.
        eager = any([math.log(y - c) > 0.5 for c in cs])
        failed = False
    except ValueError:
        eager = False
        failed = True
    return (lazy and z > 0.0) if failed else (lazy != eager)
