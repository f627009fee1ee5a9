# expect: compiled
def is_in_constraints_co(x, y, z):
    # A negative base to a fractional power is complex; when its modulus overflows,
    # complex ** raises OverflowError ("complex exponentiation") right away.
    big = x * 1e300
    try:
        p = big ** 1.5
        q = (y * 1e-300) ** -1.5
    except OverflowError:
        return z > 0.0
    return y > x
