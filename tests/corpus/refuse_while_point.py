# expect: refused: while loop whose condition depends on the point
def is_in_constraints_w(x, y, z):
    r = abs(x) + 1.0
    while r > 1.0:
        r = r / 2.0
    return r < 0.75
