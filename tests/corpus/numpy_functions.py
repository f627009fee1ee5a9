# expect: compiled
import numpy as np
def is_in_constraints_arc(x, y, z):
    ang = np.rad2deg(np.arctan2(y, x))
    r = np.hypot(x, y)
    h = np.clip(z, 0.0, 2.0)
    if np.abs(ang) < 60 and np.minimum(r, 5.0) > 1.0 and np.maximum(h, 0.5) < 1.5:
        return True
    return False
