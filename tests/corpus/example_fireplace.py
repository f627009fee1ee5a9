# expect: compiled
# S4 of the STPR paper: keep away from the fireplace heat.
# H(d) = H0 * exp(-alpha * d); forbidden where H > H_safe or d < d_safe.
import math

def is_in_constraints_fireplace(x, y, z):
    # Heat intensity decays exponentially with distance from the fireplace.
    fx, fy, fz = 0.5, 1.10, 0.0
    H0, alpha, H_safe, d_safe = 1000.0, 0.5, 50.0, 0.5
    d = math.sqrt((x - fx) ** 2 + (y - fy) ** 2 + (z - fz) ** 2)
    heat = H0 * math.exp(-alpha * d)
    return heat > H_safe or d < d_safe

def get_bounding_box_fireplace():
    r = math.log(1000.0 / 50.0) / 0.5
    return (0.5 - r, 0.5 + r, 1.10 - r, 1.10 + r, -r, r)
