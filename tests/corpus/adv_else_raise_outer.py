# expect: compiled
import math


def is_in_constraints_er(x, y, z):
    try:
        try:
            q = math.sqrt(x + 3.0) - 1.5      # ValueError for x < -3
        except ValueError:
            q = 0.5
        else:
            q = math.log(q)                   # ValueError for q <= 0: raised in else,
                                              # so not caught by the handler above
        r = q < y
    except ValueError:
        r = z > 1.0
    return r
