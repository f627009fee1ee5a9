# expect: compiled
def is_in_constraints_s(x, y, z):
    mode = "strict"
    return x > 0 if mode == "strict" else y > 0
