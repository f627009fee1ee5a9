# expect: compiled
import math
def is_in_constraints_hot(x, y, z):
    return math.exp(x * 80) > 1e10 or math.exp(-y) < 0.1
