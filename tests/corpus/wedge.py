# expect: compiled
import math
def is_in_constraints_wedge(x, y, z):
    angle = math.degrees(math.atan2(y - 0.5, x + 0.5))
    r = math.sqrt((x + 0.5) ** 2 + (y - 0.5) ** 2)
    return -30.0 <= angle <= 45.0 and r < 4 and 0 <= z <= 2
