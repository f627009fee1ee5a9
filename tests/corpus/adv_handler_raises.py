# expect: compiled
import math


def is_in_constraints_hr(x, y, z):
    try:
        try:
            a = math.sqrt(x)          # ValueError for x < 0
        except ValueError:
            a = 1.0 / int(y / 3.0)    # ZeroDivisionError for -3 < y < 3 ...
        except ZeroDivisionError:
            a = 100.0                 # ... which this sibling handler does not catch
    except ArithmeticError:
        a = -5.0
    return a > 0.3 or z > 4.0
