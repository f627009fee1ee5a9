# expect: compiled
import math
def is_in_constraints_spiral(x, y, z):
    total = 0.0
    for k in range(8):
        a = k * math.pi / 4
        total += math.cos(a) * x + math.sin(a) * y
    n = 0
    for i in range(1, 10, 3):
        n += i
    return total > 1.0 and n == 12 and z < 2
