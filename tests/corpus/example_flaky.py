# expect: refused: more than 256 iterations
# Answers that are not bools, an exception at the origin, and a slow region.
import math

def is_in_constraints_flaky(x, y, z):
    if x == 0.0 and y == 0.0:
        raise ValueError("undefined at the origin")
    if math.isnan(x):
        return None
    if x > 4.0:
        total = 0
        for i in range(3000):
            total += i
    return x * x + y * y < 4.0

def get_bounding_box_flaky():
    return (-5.0, 5.0, -5.0, 5.0, 0.0, 1.0)
