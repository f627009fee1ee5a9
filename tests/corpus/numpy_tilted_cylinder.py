# expect: compiled
import numpy as np

def is_in_constraints_pole(x, y, z):
    """
    A tilted support pole (radius 0.35) from its foot at (1, -1, 0) to (1, 0, 2),
    with a lamp globe of radius 0.4 on top.
    """
    base = np.array([1, -1, 0])
    axis = np.array([0.0, 1.0, 2.0])
    length = np.linalg.norm(axis)
    unit = axis / length
    radius = 0.35

    v = np.array([x, y, z]) - base
    along = np.dot(v, unit)
    radial = v - along * unit
    rx, ry, rz = radial
    rad = np.sqrt(rx ** 2 + ry ** 2 + radial[-1] ** 2)
    # signed distance to the capped cylinder (nan propagates through np.maximum)
    sd = np.maximum(rad - radius, np.maximum(-along, along - length))
    best = np.inf
    best = np.minimum(best, sd)
    globe = np.linalg.norm(v - axis) - 0.4
    best = np.minimum(best, globe)
    return bool(best <= 0.0)

def get_bounding_box_pole():
    return (0.6, 1.4, -1.4, 0.4, -0.4, 2.4)
