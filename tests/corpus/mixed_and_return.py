# expect: compiled
def is_in_constraints_mixed(x, y, z):
    d = x * x + y * y
    return d < 4 and z
