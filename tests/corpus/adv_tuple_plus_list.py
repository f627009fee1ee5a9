# expect: compiled
def is_in_constraints_tl(x, y, z):
    base = (1.0, 2.0)
    try:
        pts = base + [x]          # TypeError: can only concatenate tuple (not "list")
    except TypeError:
        pts = (0.0, 0.0, y)
    return pts[2] > 0.5
