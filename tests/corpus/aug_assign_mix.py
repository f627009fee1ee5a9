# expect: compiled
def is_in_constraints_acc(x, y, z):
    s = 0
    s += 1
    s *= 3
    s -= 1
    f = x
    f /= 2
    f //= 0.25
    f **= 2
    return f + s > 5 and y >= -2
