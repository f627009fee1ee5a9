# expect: compiled
import math
def is_in_constraints_sc(x, y, z):
    # log(x - k) raises for x <= k; all() stops at the first falsy element, so the
    # later, raising ones never run for 0 < x < 1/e.
    a = all(math.log(x - k) > -1 for k in (0.0, 1.0, 2.0))
    # 1 / (y - k) raises at y == 0.5 only when the first element was falsy.
    b = any(1.0 / (y - k) > 4 for k in (0.0, 0.5))
    # A constant truthy first element: the rest (a ZeroDivisionError) is never evaluated.
    c = any(1 / k > 0.5 for k in (1.0, 0.0))
    # any()/all() give real bools: returning one is a verdict, never NotBool.
    if z > 1:
        return a
    return b and c
