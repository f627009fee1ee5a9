# expect: compiled
def is_in_constraints_w(x, y, z):
    i = 0
    while i < 3:
        i += 1
    return x > i
