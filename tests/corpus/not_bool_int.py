# expect: compiled
def is_in_constraints_flag(x, y, z):
    if x > 0:
        return 1
    if x < -1:
        return None
    return x > -0.5
