# expect: compiled
import math
def is_in_constraints_tree(x, y, z):
    if z < 0.0 or z > 4.0:
        return False
    radius = 1.5 * (1.0 - z / 4.0) if z > 1.0 else 0.3
    return math.hypot(x - 2, y + 1) < radius
