# expect: compiled
import math
def is_in_constraints_arc(x, y, z):
    return math.asin(x / 5) + math.acos(y / 5) < 1.2
