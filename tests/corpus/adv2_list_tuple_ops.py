# expect: compiled
def is_in_constraints_lt(x, y, z):
    pts = [x, y]
    tup = (x, y)
    same = pts == tup                 # a list never equals a tuple: False
    other = pts != tup                # True
    both = pts + [z]                  # list + list: a list of three
    sq = [v * v for v in (x, y)]      # a list comprehension builds a list
    try:
        bad = sq + (z,)               # list + tuple: TypeError
        k = 1.0
    except TypeError:
        k = 2.0
    return (not same) and other and both[2] + k > 1.5 and len(sq + both) == 5
