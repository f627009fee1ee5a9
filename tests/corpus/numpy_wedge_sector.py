# expect: compiled
import numpy as np

def is_in_constraints_arm(x, y, z):
    """
    The swept wedge of a robot arm on a table: everything within reach of the
    base and within +-40 degrees of the arm's heading, between 0.2 m and 1.6 m height.
    """
    base_x, base_y = 0.5, -0.5
    heading = 150.0          # degrees
    half_width = 40.0        # degrees
    reach = 2.0
    dx = x - base_x
    dy = y - base_y
    angle = np.degrees(np.arctan2(dy, dx))
    rel = angle - heading
    if rel > 180:
        rel -= 360
    if rel < -180:
        rel = rel + 360.0
    r = np.hypot(dx, dy)
    if r > reach or r < 0.05:
        return False
    if not (0.2 <= z <= 1.6):
        return False
    return bool(np.fabs(rel) <= half_width)

def get_bounding_box_arm():
    return (0.5 - 2.0, 0.5 + 2.0, -0.5 - 2.0, -0.5 + 2.0, 0.2, 1.6)
