# expect: compiled
BOXES = [
    (0.0, 1.0, 0.0, 1.0, 0.0, 2.0),
    (2.0, 3.5, -1.0, 0.5, 0.0, 1.0),
    (-3.0, -2.0, -3.0, -2.0, 0.0, 3.0),
]
def is_in_constraints_boxes(x, y, z):
    for (x0, x1, y0, y1, z0, z1) in BOXES:
        if x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1:
            return True
    return False
def get_bounding_box_boxes():
    return (-3.0, 3.5, -3.0, 1.0, 0.0, 3.0)
