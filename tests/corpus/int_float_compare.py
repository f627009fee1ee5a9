# expect: compiled
import math
def is_in_constraints_cmp(x, y, z):
    k = math.ceil(x)
    return k > y or k == z or math.trunc(y) < 3 and pow(2, 3) > z
