# expect: compiled
import math


def is_in_constraints_fl(x, y, z):
    # An int beyond 2**53 that a float cannot hold: math.floor/ceil/trunc of an int
    # return it unchanged (int.__floor__), they do not go through float.
    k = int(x * 1e17) + 1
    m = math.floor(k)
    c = math.ceil(k)
    return m != k or c != k or y > 4.0
