# expect: refused: string passed to
def is_in_constraints_s(x, y, z):
    scale = "2.5"
    return x * float(scale) > 1
