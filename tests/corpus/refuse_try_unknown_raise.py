# expect: refused: class is not known
def is_in_constraints_t(x, y, z):
    try:
        if x > 1:
            raise RuntimeError("too far")
        return x < 0
    except ValueError:
        return False
