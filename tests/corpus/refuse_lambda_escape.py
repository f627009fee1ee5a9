# expect: refused: lambda called outside the scope
def is_in_constraints_q(x, y, z):
    fs = [lambda v: v * k for k in (1.0, 2.0)]
    return fs[0](x) < 1
