# expect: compiled
import math
def is_in_constraints_wave(x, y, z):
    return z < 1 + 0.5 * math.sin(x * 2) * math.cos(y) and math.tan(x / 10) < 0.5 and math.atan(y) > -1
