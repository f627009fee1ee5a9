# expect: compiled
import math
def is_in_constraints_walls(x, y, z):
    count = 0
    total = 0.0
    for i in range(6):
        if i % 2 == 1:
            continue
        d = abs(x - i * 0.75)
        if d > 2.0:
            continue
        if d < 0.05:
            return True
        total += 1.0 / d
        count += 1
        if total > 40:
            break
    found = False
    for a in (1.0, 2.0):
        for b in (0.5, -0.5, 1.5):
            if b < 0:
                continue
            if abs(y - a * b) < 0.1:
                found = True
                break
        else:
            continue
        break
    score = total / count if count else 0.0
    return found or (score > 3 and math.isfinite(score) and z < 2)
