# expect: compiled
import math
import numpy as np

def is_in_constraints_antenna(x, y, z):
    """
    The radio antenna on the mast radiates in an elevation band between 10 and 40
    degrees (within 4 m), and straight up in a cone steeper than 75 degrees
    (within 3 m). The mast's sector facing the wall (azimuth 90..180) is shielded.
    """
    ax, ay, az = 0.0, 0.0, 1.0
    dx = np.float64(x - ax)
    dy = np.float64(y - ay)
    dz = np.float64(z - az)
    horiz = np.hypot(dx, dy)
    dist = math.sqrt(horiz ** 2 + dz ** 2)
    elev = np.degrees(np.arctan(dz / horiz))     # +-90 on the mast axis, nan at the antenna
    azimuth = math.degrees(math.atan2(dy, dx))
    heading = np.float64(np.nan)
    if horiz > 0:
        heading = np.rad2deg(np.arcsin(dy / horiz))
    if azimuth >= 90.0 and azimuth <= 180.0:
        return False
    if heading > 60.0 and dx > 0:
        return False
    if dist < 4.0 and elev >= 10.0 and elev <= 40.0:
        return True
    if dist < 3.0 and (elev > 75.0 or dz > horiz * np.tan(np.radians(75))):
        return True
    return False

def get_bounding_box_antenna():
    return (-4.0, 4.0, -4.0, 4.0, 1.0, 4.0)
