# expect: compiled
import math
def is_in_constraints_logzone(x, y, z):
    return math.log(x) + math.log10(y + 3) + math.log(z + 5, 2) < 1.5
