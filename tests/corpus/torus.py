# expect: compiled
import math
def is_in_constraints_donut(x, y, z):
    R, r = 2.0, 0.5
    q = math.sqrt(x ** 2 + y ** 2) - R
    return q * q + (z - 1) ** 2 < r * r
