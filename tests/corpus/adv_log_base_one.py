# expect: compiled
import math


def is_in_constraints_lb(x, y, z):
    try:
        # base 1 (for -1 < y < 1): log(b) is 0, ZeroDivisionError from the division;
        # base 0 or negative: ValueError, not caught here.
        v = math.log(abs(x) + 2.0, int(y) + 1)
    except ZeroDivisionError:
        v = -1.0
    return v < z
