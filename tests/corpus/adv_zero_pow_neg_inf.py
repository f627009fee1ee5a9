# expect: compiled
def is_in_constraints_zp(x, y, z):
    base = max(x, 0.0)        # 0.0 (or -0.0) whenever x <= 0
    e = y * 1e308 * 10.0      # -inf for y < -0.18, +inf for y > 0.18, finite between
    try:
        # CPython: 0.0 ** -inf is inf (the infinite exponent is handled before the
        # zero base); only 0.0 ** (finite negative) raises ZeroDivisionError.
        p = base ** e
    except ZeroDivisionError:
        return False
    return p > 1.0 or z > 5.0
