# expect: compiled
import math
OBSTACLES = [(1.0, 1.0), (-2.0, 0.5), (0.0, -3.0), (2.5, -1.5)]
RADIUS = 0.6
def clearance(x, y):
    return min(math.hypot(x - ox, y - oy) for ox, oy in OBSTACLES)
def is_in_constraints_obstacles(x, y, z):
    ds = [math.dist((x, y), c) for c in OBSTACLES]
    d0, d1, d2, d3 = ds
    nearest = min(ds)
    far = max(d for d in ds)
    total = sum(ds)
    if clearance(x, y) != nearest or ds[-1] != d3:
        return None
    return nearest < RADIUS or (far > 7.5 and total / len(ds) > 4.0 and z > 1)
def get_bounding_box_obstacles():
    return (-3, 3.5, -4, 2, 0, 2)
