# expect: compiled
import math


def is_in_constraints_fm(x, y, z):
    tag = 0
    try:
        a = x % int(y)               # float % int 0: ZeroDivisionError ("float modulo")
        b = math.fmod(z, int(x))     # fmod(z, 0): ValueError, not a ZeroDivisionError
    except ZeroDivisionError:
        a, b = 1.0, 2.0
        tag = 1
    finally:
        tag = tag + 10
    return (a + b < z and tag > 5) or tag == 11 and x > 0
