# expect: compiled
def is_in_constraints_cf(x, y, z):
    # x ** 0.5 is complex for x < 0; complex has no // or %: TypeError, even when the
    # divisor is 0 (not ZeroDivisionError), and even if the result is never used.
    try:
        q = (x ** 0.5) // y
        r = (x ** 0.5) % 2.0
    except ZeroDivisionError:
        return z > 0.0
    except TypeError:
        return y > 1.0
    return x + y < 3.0
