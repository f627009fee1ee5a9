# expect: compiled
import math

def is_in_constraints_zone(x, y, z):
    if x > 0:
        r = math.hypot(x, y)
    elif x < -2:
        r = 5.0
    if y > 1:
        limit = 3.0
    if z > 0:
        return r < 2.0
    try:
        return r < limit
    except NameError:
        return z < -3
