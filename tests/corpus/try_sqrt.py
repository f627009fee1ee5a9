# expect: compiled
import math
def is_in_constraints_t(x, y, z):
    try:
        return math.sqrt(x) < 1
    except ValueError:
        return False
