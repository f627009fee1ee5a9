# expect: compiled
import math
CENTER_X = 1.25
CENTER_Y = -0.75
RADIUS = 2 ** 0.5
RADIUS_SQ = RADIUS * RADIUS
Z_MAX = 2
TOL = 1e-9
def is_in_constraints_pool(x, y, z):
    """Pool area."""
    dx = x - CENTER_X
    dy = y - CENTER_Y
    return dx * dx + dy * dy <= RADIUS_SQ + TOL and z <= Z_MAX
