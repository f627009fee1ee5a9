# expect: compiled
def is_in_constraints_step(x, y, z):
    h = 0.5 if x < 0 else (1.0 if x < 2 else 1.5)
    return 0 < z < h < 1.2 and -1 <= y <= 1
