# expect: compiled
import math


def is_in_constraints_fb(x, y, z):
    hits = 0
    for k in (1.0, 2.0, 3.0, 4.0):
        try:
            r = math.sqrt(x * k - y)
        except ValueError:
            if z > 2.0:
                break
            continue
        if r > 4.0:
            hits += 10
            break
        hits += 1
    else:
        hits += 100
    return hits % 2 == 1 or hits > 50
