# expect: compiled
import math

dist = lambda ax, ay, bx, by: math.sqrt((ax - bx) ** 2 + (ay - by) ** 2)
CENTERS = [(0.0, 0.0), (2.0, 1.0), (-1.5, 2.5)]

def is_in_constraints_lamp(x, y, z):
    """Forbidden within 1.2 m of any lamp post, below 2 m."""
    near = lambda c, r=1.2: dist(x, y, c[0], c[1]) <= r
    h = z
    too_low = lambda: h < 2.0
    hits = [near(c) for c in CENTERS]
    scale = lambda v, k=0.5: v * k
    return any(hits) and too_low() or scale(x) > 2.5
