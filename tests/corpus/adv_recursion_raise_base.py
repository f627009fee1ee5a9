# expect: compiled
import math


def descend(n, v):
    if n == 0:
        if v < 0.0:
            raise ValueError("below the floor")
        return math.sqrt(v)
    return descend(n - 1, v - 0.5)


def is_in_constraints_rb(x, y, z):
    try:
        h = descend(4, x)             # raises at the base for x < 2
    except ArithmeticError:
        return False
    except ValueError:
        return y > 0.0
    return h < z
