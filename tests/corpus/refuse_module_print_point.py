# expect: refused: module-level statement
import math
print("radius", math.sqrt(2))
def is_in_constraints_p(x, y, z):
    return x > 0
