# expect: compiled
import numpy as np

OBSTACLE = (1.0, 0.0, 0.5)
RHO0 = 0.75        # influence distance of the repulsive field
ETA = 0.2
U_MAX = 1.0

def is_in_constraints_pillar(x, y, z):
    """Repulsive potential field around a pillar: forbidden where it is too strong."""
    dx = np.float64(x) - OBSTACLE[0]
    dy = y - np.float64(OBSTACLE[1])
    dz = np.float64(z) - OBSTACLE[2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    if d > RHO0:
        return False
    # inverse distance: inf at the pillar's centre (numpy does not raise)
    inv = 1.0 / d
    u = 0.5 * ETA * (inv - 1.0 / RHO0) ** 2
    if u >= U_MAX:
        return True
    # a second, sharper inverse-square term on the pillar's axis
    rho_xy = np.sqrt(dx ** 2 + dy ** 2)
    axial = 0.02 * rho_xy ** -2
    bits = np.log2(1 + axial)
    return bool(bits > 1.0)

def get_bounding_box_pillar():
    return (1.0 - RHO0, 1.0 + RHO0, -RHO0, RHO0, 0.5 - RHO0, 0.5 + RHO0)
