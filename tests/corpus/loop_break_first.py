# expect: compiled
import math
ZONES = [(0.0, 0.0, 1.0), (3.0, 0.0, 1.5), (0.0, 3.0, 0.5), (-2.0, -2.0, 1.0)]
def is_in_constraints_zones(x, y, z):
    hit = None
    for k, (cx, cy, r) in enumerate(ZONES):
        if math.hypot(x - cx, y - cy) <= r:
            hit = k
            break
    else:
        hit = -1
    if hit == -1:
        return False
    # for-else: the else runs only when no break happened.
    for lim in (0.5, 1.0, 2.0):
        if z < lim:
            level = lim
            break
    else:
        return None
    return hit != 2 and level <= 1.0
