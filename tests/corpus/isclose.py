# expect: compiled
import math
def is_in_constraints_plane(x, y, z):
    return math.isclose(z, round(z), abs_tol=0.05) and not math.isclose(x, y, rel_tol=0.1)
