# expect: compiled
BOXES = [
    (0.0, 1.0, 0.0, 1.0),
    (2.0, 3.5, -1.0, 0.5),
    (-3.0, -2.0, -3.0, -2.0),
]
def is_in_constraints_boxes(x, y, z):
    """Forbidden inside any of the boxes, up to 2 m."""
    inside = any(x0 <= x <= x1 and y0 <= y <= y1 for (x0, x1, y0, y1) in BOXES)
    return inside and 0.0 <= z <= 2.0
def get_bounding_box_boxes():
    return (min(b[0] for b in BOXES), max([b[1] for b in BOXES]),
            min(b[2] for b in BOXES), max(b[3] for b in BOXES), 0, 2.0)
