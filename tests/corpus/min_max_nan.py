# expect: compiled
def is_in_constraints_minmax(x, y, z):
    a = max(x, y, 0.5)
    b = min((y, z, -1.0))
    c = max(0.0, x)
    return a - b > 3 or c > 2
