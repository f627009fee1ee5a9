# expect: compiled
import math
APEX = (1.0, 2.0, 3.0)
HALF_ANGLE = math.radians(25)
HEIGHT = 3.0
def is_in_constraints_cone(x, y, z):
    ax, ay, az = APEX
    dz = az - z
    if dz < 0 or dz > HEIGHT:
        return False
    r = math.hypot(x - ax, y - ay)
    return r <= dz * math.tan(HALF_ANGLE)
def get_bounding_box_cone():
    r = HEIGHT * math.tan(HALF_ANGLE)
    return (APEX[0] - r, APEX[0] + r, APEX[1] - r, APEX[1] + r, APEX[2] - HEIGHT, APEX[2])
