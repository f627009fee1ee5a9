# expect: compiled
def is_in_constraints_strict(x, y, z):
    if x > 100:
        raise ValueError("out of range")
    assert y < 50, "y too big"
    return x > 0
