# expect: compiled
import numpy as np

CABLE_RADIUS = 0.25

def _dist_to_segment(p, a, b):
    ab = b - a
    ap = p - a
    t = np.dot(ap, ab) / np.dot(ab, ab)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t * ab
    return np.linalg.norm(p - closest)

def is_in_constraints_cable(x, y, z):
    """
    Keep the gripper away from the charging cable lying across the floor,
    which runs from the wall socket to the charger and then up to the desk.
    """
    p = np.array([x, y, z])
    socket = np.array([-1, 1.5, 0.3])
    charger = np.array([1.0, -0.5, 0.0])
    desk = np.asarray((1.0, -0.5, 0.75))
    d1 = _dist_to_segment(p, socket, charger)
    d2 = _dist_to_segment(p, charger, desk)
    d = np.minimum(d1, d2)
    return bool(d <= CABLE_RADIUS)

def get_bounding_box_cable():
    r = CABLE_RADIUS
    return (-1.0 - r, 1.0 + r, -0.5 - r, 1.5 + r, 0.0 - r, 0.75 + r)
