# expect: compiled
def is_in_constraints_powers(x, y, z):
    a = x ** 3 - 2 * y ** 2 + z ** -1
    b = 2 ** -2 + (y * 3) ** 4
    return a + b < 3.0
