# expect: compiled
def is_in_constraints_l(x, y, z):
    ds = [abs(x - c) for c in (0, 1, 2)]
    return min(ds) < 0.1
