# expect: compiled
def is_in_constraints_hyper(x, y, z):
    return 1 / x + 1 / (y - 1) > 2 and z < 1
