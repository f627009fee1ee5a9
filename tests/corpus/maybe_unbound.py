# expect: compiled
def is_in_constraints_u(x, y, z):
    if x > 0:
        r = 1.0
    return y < r
