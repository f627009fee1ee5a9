# expect: refused: global/nonlocal
COUNT = 0
def is_in_constraints_g(x, y, z):
    global COUNT
    COUNT += 1
    return x > 0
