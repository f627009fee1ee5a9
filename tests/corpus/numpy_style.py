# expect: compiled
import numpy as np
def is_in_constraints_lamp(x, y, z):
    p = np.array([x, y, z])
    c = np.array([0.5, -1.0, 1.2])
    d = np.linalg.norm(p - c)
    return bool(d < 0.8)
