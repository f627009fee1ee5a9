# expect: compiled
def is_in_constraints_we(x, y, z):
    mode = "grid"
    i = 0
    found = False
    while i < 5:
        i += 1
        if x < i - 3.5:
            found = True
            break
    else:
        found = "ri" in mode and y > 0
    n = 0
    while n < 3:
        n += 1
        if z > n:
            continue
        if z < -n - 2:
            break
    else:
        n = n * 2
    return found and n == 6 or "gx" in mode
