# expect: compiled
def is_in_constraints_room(x, y, z):
    if z < 0:
        return False
    elif z > 3:
        return False
    if x < -5 or x > 5:
        return False
    if y < -5:
        return False
    else:
        inside = y < 5
    if not inside:
        return False
    return abs(x) < 1 or abs(y) < 1
