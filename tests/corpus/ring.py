# expect: compiled
import math
def is_in_constraints_ring(x, y, z):
    r = math.sqrt(x * x + y * y)
    inner, outer = 1.5, 2.5
    return inner <= r <= outer and abs(z - 1) < 0.25
def get_bounding_box_ring():
    return (-2.5, 2.5, -2.5, 2.5, 0.75, 1.25)
