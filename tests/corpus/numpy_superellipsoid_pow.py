# expect: compiled
import numpy as np

def is_in_constraints_sofa(x, y, z):
    """
    The sofa, modelled as a rounded box (superellipsoid of exponent 6) with a
    thin padding shell around it. True means forbidden.
    """
    center = np.array([0.0, -1.0, 0.5])
    semi = np.array([1.1, 0.45, 0.5])
    n = 6
    p = np.array([x, y, z])
    s = np.absolute(p - center) / semi
    sx, sy, sz = np.square(s)
    f = sx ** (n / 2) + sy ** (n / 2) + sz ** (n / 2)   # inf far away, no OverflowError
    # log(0) = -inf at the very centre
    if np.log(f) <= np.log(1.2):
        return True
    # the backrest: rises behind the seat (y > center), profile ~ t^1.5
    t = (p[1] - center[1]) / semi[1]
    lift = t ** 1.5                       # nan in front of the backrest (t < 0)
    if lift <= 1.0 and f <= 2 ** (1.0 + lift) and z <= 1.0:
        return True
    return False

def get_bounding_box_sofa():
    # seat: every |s| <= 1.2 ** (1 / 6); backrest: |s| <= 4 ** (1 / 6) < 1.26, y <= -0.55, z <= 1
    return (-1.4, 1.4, -1.55, -0.5, -0.15, 1.05)
