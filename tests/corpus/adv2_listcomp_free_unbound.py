# expect: refused: may be unbound where a list comprehension reads it
def is_in_constraints_lf(x, y, z):
    if x > 0:
        v = x
    try:
        # In 3.11 a list comprehension is a function of its own: an unbound v read in
        # it is a NameError, which `except UnboundLocalError` does not catch.
        vals = [v + c for c in (y, z)]
    except UnboundLocalError:
        return True
    return vals[0] > 1.0 or vals[1] < -1.0
