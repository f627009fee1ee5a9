# expect: compiled
def is_in_constraints_blob(x, y, z):
    a, b, c = 2.0, 1.0, 0.5
    v = (x / a) ** 2 + (y / b) ** 2 + ((z - 1) / c) ** 2
    return v <= 1
