# expect: compiled
import math

def is_in_constraints_pit(x, y, z):
    """
    Check if the input satisfies constraints.
    """
    hole_x, hole_y, radius = -3.5, -1.5, 0.5
    return math.hypot(x - hole_x, y - hole_y) <= radius

def get_bounding_box_pit():
    return (-4.0, -3.0, -2.0, -1.0, -1.0, 0.5)
