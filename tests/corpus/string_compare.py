# expect: compiled
SHAPE = "sphere"
UNITS = "m"

def is_in_constraints_obj(x, y, z, ):
    mode = "inside"
    r = 1.5 if UNITS == "m" else 150.0
    if SHAPE in ("sphere", "ball"):
        d = x * x + y * y + z * z
    elif SHAPE == "cylinder":
        d = x * x + y * y
    else:
        d = 0.0
    hit = d <= r * r
    if mode != "inside":
        hit = not hit
    return hit and "sph" in SHAPE
