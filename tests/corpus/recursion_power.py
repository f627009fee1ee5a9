# expect: compiled
def power(b, n):
    if n == 0:
        return 1.0
    return b * power(b, n - 1)

def layers(v, depth=3):
    if depth <= 0:
        return v
    return layers(abs(v - 1.0), depth - 1)

def is_in_constraints_rp(x, y, z):
    return power(x, 4) + power(y, 2) < 3 and layers(z) < 0.8
