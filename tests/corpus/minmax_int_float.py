# expect: refused: min/max mixing an int and a float
import math


def is_in_constraints_ramp(x, y, z):
    # max returns the int 0 where y <= 2: -0 is 0, and atan2(0, x < 0) is pi.
    depth = max(0, y - 2.0)
    return math.atan2(-depth, x) > 0 or max(2, z) ** 1100 > 5
