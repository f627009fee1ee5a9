# expect: compiled
sq = lambda v: v * v
def is_in_constraints_q(x, y, z):
    return sq(x) < 1
