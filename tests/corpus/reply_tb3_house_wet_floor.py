# expect: compiled
import math

def is_in_constraints_wet_floor(x, y, z):
    """
    Check if the input satisfies constraints.
    Parameters:
    - x, y, z (float): Point coordinates.
    Returns:
    - bool: True if point is forbidden, otherwise False
    """
    center_x, center_y = 1.0, -0.6
    radius = 0.6
    # The wet patch is on the floor; anything driving over it touches it.
    return math.hypot(x - center_x, y - center_y) <= radius and -0.1 <= z <= 0.5

def get_bounding_box_wet_floor():
    """
    Returns:
    - tuple of 6 floats (xmin, xmax, ymin, ymax, zmin, zmax) containing every forbidden point
    """
    return (0.4, 1.6, -1.2, 0.0, -0.1, 0.5)
