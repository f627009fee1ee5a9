# expect: compiled
RADIUS = 2.0
print("loaded predicate, radius", RADIUS, sep=" ", end="\n")
print(-1, 2.5, None, True)

def is_in_constraints_p(x, y, z):
    return x * x + y * y < RADIUS
