# expect: compiled
def is_in_constraints_wall(x, y, z):
    nx, ny, nz = 0.6, 0.8, 0.0
    d = 1.5
    return nx * x + ny * y + nz * z - d > 0 and z < 2.5
