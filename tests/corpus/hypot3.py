# expect: compiled
import math
def is_in_constraints_ball(x, y, z):
    return math.hypot(x - 1, y, z - 1) < 1.25 or math.fabs(math.copysign(x, y)) > 9
