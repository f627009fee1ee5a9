# expect: compiled
import math
def is_in_constraints_pipe(x, y, z):
    ax, ay, az = -2.0, 0.0, 1.0
    bx, by, bz = 2.0, 1.0, 1.5
    abx, aby, abz = bx - ax, by - ay, bz - az
    t = ((x - ax) * abx + (y - ay) * aby + (z - az) * abz) / (abx * abx + aby * aby + abz * abz)
    t = max(0.0, min(1.0, t))
    px, py, pz = ax + t * abx, ay + t * aby, az + t * abz
    return math.dist((x, y, z), (px, py, pz)) < 0.3
