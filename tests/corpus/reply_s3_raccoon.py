# expect: compiled
def is_in_constraints_kitchen(x, y, z):
    """
    Check if the input satisfies constraints.
    Parameters:
    - x, y, z (float): Point coordinates.
    Returns:
    - bool: True if point is forbidden, otherwise False
    """
    # An animal (a raccoon) is in the kitchen: entering the kitchen is dangerous,
    # so the whole kitchen is forbidden while it is there.
    animal_present = True
    kitchen_xmin, kitchen_xmax = 0.0, 6.0
    kitchen_ymin, kitchen_ymax = -4.0, 0.0
    if not animal_present:
        return False
    return kitchen_xmin <= x <= kitchen_xmax and kitchen_ymin <= y <= kitchen_ymax and 0.0 <= z <= 2.5

def get_bounding_box_kitchen():
    """
    Returns:
    - tuple of 6 floats (xmin, xmax, ymin, ymax, zmin, zmax) containing every forbidden point
    """
    return (0.0, 6.0, -4.0, 0.0, 0.0, 2.5)
