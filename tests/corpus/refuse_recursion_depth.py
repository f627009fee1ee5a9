# expect: refused: recursive call
def halve(v):
    if v < 1.0:
        return v
    return halve(v / 2.0)
def is_in_constraints_r(x, y, z):
    return halve(abs(x)) > 0.5
