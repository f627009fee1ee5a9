# expect: compiled
import numpy as np

def is_in_constraints_carousel(x, y, z):
    """
    A rotating carousel: an annular platform (inner radius 0.8, outer 2.0) between
    0.0 and 0.5 m, plus the central post (radius 0.2) up to 2.2 m.
    """
    cx, cy = 0.0, 0.5
    r = np.hypot(x - cx, y - cy)
    h = np.float64(z)
    in_ring = (r >= 0.8) & (r <= 2.0)
    in_band = (h >= 0.0) & (h <= 0.5)
    on_post = (r < 0.2) & (np.float64(0.0) <= h <= np.float64(2.2))
    hit = in_ring & in_band | on_post
    if not hit:
        return False
    return True

def get_bounding_box_carousel():
    return (-2.0, 2.0, -1.5, 2.5, 0.0, 2.2)
