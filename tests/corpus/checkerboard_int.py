# expect: compiled
import math
def is_in_constraints_tiles(x, y, z):
    i = math.floor(x / 0.5)
    j = int(y // 0.5)
    return (i + j) % 2 == 0 and z < 0.1
