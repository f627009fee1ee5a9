# expect: compiled
# A predicate whose bounding box is too small: fuzz finds forbidden points outside it.
def is_in_constraints_rug(x, y, z):
    return -1.0 <= x <= 1.0 and -1.0 <= y <= 1.0 and z < 0.1

def get_bounding_box_rug():
    return (-0.5, 0.5, -0.5, 0.5, 0.0, 0.1)
