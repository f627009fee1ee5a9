# expect: compiled


def is_in_constraints_big(x, y, z):
    # Floats against ints a float cannot hold: Python compares them exactly (2**53 is
    # not 2**53 + 1), and int / int is correctly rounded ((2**53 + 1) / 3 is exact).
    f = 9007199254740992.0 + x * 0.0
    if f == 2**53 + 1 or f in (7, 2**53 + 1) or f > 2**53 + 1:
        return True
    if (2**53 + 1) // 1 / 3 != 3002399751580331.0:
        return True
    k = round(y) + 2**53 + 1
    return k / 3 == 3002399751580331.0
