# expect: compiled
K = (1.0, 2.0, 3.0)
def is_in_constraints_scope(x, y, z):
    v = x
    # The comprehension's v does not leak; its first iterable is the outer scope's.
    vs = [v * 2 for v in (v, y)]
    n = len([k for k in K if k > v])
    x2, y2 = vs
    for k in vs:
        pass
    return v == x and x2 == 2 * x and y2 == y * 2 and k == y2 and n >= 1 and z < 1
