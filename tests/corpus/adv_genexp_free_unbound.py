# expect: compiled
def is_in_constraints_gf(x, y, z):
    if x > 0:
        v = x
    if y > 0:
        w = y
    try:
        # w is read by the first iterable, in the function: UnboundLocalError.
        # v is read inside the generator, where it is a free variable: in CPython 3.11
        # that is a NameError ("cannot access free variable"), which an
        # `except UnboundLocalError` does not catch.
        near = any(v > c + z for c in (w, 1.0))
    except UnboundLocalError:
        return False
    return near
