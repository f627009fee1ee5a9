# expect: compiled
import numpy as np
def is_in_constraints_lamp(x, y, z):
    d = np.sqrt((x - 1.0) ** 2 + y ** 2)
    return d < 1.0
