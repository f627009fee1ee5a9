# expect: compiled
import numpy as np

def is_in_constraints_vase(x, y, z):
    """Keep clear of the vase on the side table."""
    if z > 1.2 or z < 0.0:
        return False
    d = np.hypot(x - 0.5, y - 0.5)
    area = np.pi * d ** 2
    if area < 0.28:
        return True
    return d < 0.6 and z < 0.8

def get_bounding_box_vase():
    return (-0.1, 1.1, -0.1, 1.1, 0.0, 1.2)
