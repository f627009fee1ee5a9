# expect: compiled
print("loading")
def is_in_constraints_p(x, y, z):
    return x > 0
