# expect: compiled
import math
POSTS = [(0.0, 0.0), (1.0, 0.5), (-1.0, 1.0), (0.5, -1.5), (2.0, 2.0)]
LEVELS = (0.25, 0.75, 1.5, 3.0)
def is_in_constraints_posts(x, y, z):
    near = sum(1 for (px, py) in POSTS if math.hypot(x - px, y - py) < 1.2)
    n_near = len([p for p in POSTS if abs(x - p[0]) < 1 if abs(y - p[1]) < 1])
    # ValueError when no level is above z: min() of an empty sequence.
    gap = min(lv - z for lv in LEVELS if lv > z)
    close = any(d < 0.3 for d in [math.hypot(x - px, y - py) for px, py in POSTS])
    weight = sum(w for w in (1.5, 2.5, 4.0) if w > 2) + sum((k for k in range(4) if k != 2), 0.5)
    return (near >= 2 or n_near >= 3 or close) and gap > 0.1 and weight == 11.0
