# expect: compiled
def f(n, x):
    if n == 0:
        return x
    return f(n - 1, x * 0.5)
def is_in_constraints_r(x, y, z):
    return f(3, x) > 1
