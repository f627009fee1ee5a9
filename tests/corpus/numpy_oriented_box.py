# expect: compiled
import math
import numpy as np

def is_in_constraints_cabinet(x, y, z):
    """
    Keep a 5 cm margin around a filing cabinet that stands rotated 30 degrees
    on the floor. Returns True if (x, y, z) is forbidden.
    """
    center = np.array([0.5, -0.5, 0.6])
    half = np.array([0.8, 0.5, 0.6])
    margin = 0.05
    yaw = np.deg2rad(30)
    ex = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    ey = np.array([-np.sin(yaw), np.cos(yaw), 0.0])

    d = np.array([x, y, z]) - center
    local = np.array([np.dot(d, ex), np.dot(d, ey), d[2]])
    q = np.abs(local) - half
    if q[0] <= 0 and q[1] <= 0 and q[-1] <= 0:
        return True
    qx, qy, qz = q
    ox = np.maximum(qx, 0.0)
    oy = np.maximum(qy, 0.0)
    oz = np.maximum(0.0, qz)
    outside = np.linalg.norm(np.array([ox, oy, oz]))
    return bool(outside <= margin)

def get_bounding_box_cabinet():
    reach = math.hypot(0.8, 0.5) + 0.05
    return (0.5 - reach, 0.5 + reach, -0.5 - reach, -0.5 + reach, 0.0 - 0.05, 1.2 + 0.05)
