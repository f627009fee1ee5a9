# expect: compiled
def is_in_constraints_vase(x, y, z):
    if z > 3:
        return False
    return math.sqrt(x ** 2 + y ** 2) < 0.4
