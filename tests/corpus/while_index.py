# expect: compiled
import math

def is_in_constraints_walls(x, y, z):
    walls = [(1.0, 0.0, 2.0), (0.0, 1.0, 1.5), (-1.0, -1.0, 3.0)]
    i = 0
    count = 0
    while i < len(walls):
        a, b, c = walls[i]
        i += 1
        if a * x + b * y > c:
            count += 1
            continue
        if count > 1:
            break
    else:
        count += 10
    n = 1
    while True:
        n *= 2
        if n >= 16:
            break
    return count >= 1 and z < n / 4
