# expect: compiled
def is_in_constraints_disk(x, y, z):
    import math
    return math.sqrt(x ** 2 + y ** 2) < 1 and z < 0.5
