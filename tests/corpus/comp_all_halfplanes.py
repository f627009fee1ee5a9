# expect: compiled
import math
# A convex polygon as half-planes a*x + b*y <= c.
PLANES = [(1.0, 0.0, 2.0), (-1.0, 0.0, 1.0), (0.0, 1.0, 1.5), (0.0, -1.0, 0.5), (1.0, 1.0, 3)]
def is_in_constraints_polygon(x, y, z):
    in_poly = all(a * x + b * y <= c for a, b, c in PLANES)
    # A list comprehension passed to all(): every element is computed first.
    low = all([z < 1.5, z >= 0])
    margins = [c - (a * x + b * y) for (a, b, c) in PLANES]
    return in_poly and low and min(margins) > 0.05 and len(margins) == 5
