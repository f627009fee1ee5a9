# expect: compiled
import math
import numpy as np

def is_in_constraints_lamp(x, y, z):
    """
    Do not block the light cone of the ceiling lamp (35 degree half angle),
    including its soft edge. Returns True if (x, y, z) is forbidden.
    """
    lx, ly, lz = -2.0, 2.0, 2.4
    dx = np.float64(x) - lx
    dy = np.float64(y) - ly
    depth = -(np.float64(z) - lz)          # positive below the lamp
    if depth <= 0 or depth > lz:
        return False
    r = math.sqrt(dx * dx + dy * dy)
    beam_r = depth * math.tan(math.radians(35.0))
    if r <= beam_r:
        return True
    # soft edge of the beam, 0.5 m wide
    edge = math.sqrt(1.0 - (r - beam_r) / 0.5)
    # the shade is open towards +x, so the edge is brighter there
    bearing = math.atan2(dy, dx)
    boost = 1 + 0.5 * math.cos(bearing) - 0.1 * abs(dy)
    return bool(edge * boost > 0.9)

def get_bounding_box_lamp():
    return (-4.1, 0.1, -0.1, 4.1, 0.0, 2.4)
