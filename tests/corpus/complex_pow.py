# expect: compiled
def is_in_constraints_weird(x, y, z):
    v = (x - 1) ** 0.5
    return v < 1 and y < 0
