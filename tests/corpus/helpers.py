# expect: compiled
import math
def dist3(ax, ay, az, bx, by, bz):
    return math.sqrt((ax - bx) ** 2 + (ay - by) ** 2 + (az - bz) ** 2)
def inside_sphere(x, y, z, c, r):
    return dist3(x, y, z, c[0], c[1], c[2]) <= r
def clamp(v, lo, hi):
    return max(lo, min(v, hi))
SPHERES = ((0.0, 0.0, 1.0, 0.5), (2.0, 1.0, 1.0, 0.75))
def is_in_constraints_balls(x, y, z):
    for cx, cy, cz, r in SPHERES:
        if inside_sphere(x, y, z, (cx, cy, cz), r):
            return True
    t = clamp(x, -1.0, 1.0)
    return dist3(x, y, z, t, 3.0, 1.0) < 0.2
