# expect: compiled
from math import sqrt, pi
def is_in_constraints_pillar(x, y, z):
    area = pi * 0.3 ** 2
    r = sqrt(area / pi)
    return sqrt((x - 1) ** 2 + (y - 1) ** 2) <= r and 0 <= z <= 3
