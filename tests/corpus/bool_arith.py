# expect: compiled
def is_in_constraints_count(x, y, z):
    n = (x > 0) + (y > 0) + (z > 0)
    return n >= 2 or -n == -1 and (x > 0) & (y < 1)
