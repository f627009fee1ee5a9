# expect: compiled
def is_in_constraints_lb(x, y, z):
    k = 1.0
    c = 0.5
    scale = lambda v, k=k: v * k     # default captured now: 1.0
    late = lambda v: v * k + off     # k and off are read when it is called
    shift = lambda v: v - c          # the function's c, not a comprehension's
    k = 3.0
    try:
        early = late(x) > 0          # off unbound yet: NameError (a free variable)
    except UnboundLocalError:
        early = True                 # not this one: a free variable's error is NameError
    except NameError:
        early = False
    off = y
    spread = any(shift(c) > 1.0 for c in (x, z))
    return early or (scale(x) > 2.0 and late(z) > 4.0) or spread
