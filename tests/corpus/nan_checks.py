# expect: compiled
import math
def is_in_constraints_guard(x, y, z):
    if math.isnan(x) or math.isinf(y):
        return True
    if not math.isfinite(z):
        return False
    return x != x or y == y and z >= 0
