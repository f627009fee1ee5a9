# expect: compiled
import math

def is_in_constraints_hole(x, y, z):
    """
    Check if the input satisfies constraints.
    Parameters:
    - x, y, z (float): Point coordinates.
    Returns:
    - bool: True if point is forbidden, otherwise False
    """
    hole_x, hole_y, hole_z = -3.5, -1.5, 0.0
    radius = 0.5
    depth = 1.0
    # The hole is a vertical cylinder from the floor down to its depth; a robot over
    # its opening (up to 0.5 m above the floor) would fall in.
    inside_circle = math.hypot(x - hole_x, y - hole_y) <= radius
    return inside_circle and (hole_z - depth) <= z <= hole_z + 0.5

def get_bounding_box_hole():
    """
    Returns:
    - tuple of 6 floats (xmin, xmax, ymin, ymax, zmin, zmax) containing every forbidden point
    """
    return (-4.0, -3.0, -2.0, -1.0, -1.0, 0.5)
