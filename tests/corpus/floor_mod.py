# expect: compiled
def is_in_constraints_stripes(x, y, z):
    return (x % 1.5) < 0.5 or (y // 2) == -1.0 or z % -2 > -0.5
