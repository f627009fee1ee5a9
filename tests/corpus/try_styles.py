# expect: compiled
import math

def cone_height(r2, d2, h):
    try:
        return math.sqrt(r2 - d2) < h
    except ValueError:
        return False

def safe_ratio(a, b):
    try:
        q = a / b
    except (ZeroDivisionError, OverflowError):
        q = 0.0
    else:
        q = q * 2
    finally:
        pass
    return q

def is_in_constraints_c(x, y, z):
    inside = cone_height(4.0, x * x + y * y, z)
    try:
        e = math.exp(x * 200)
        t = math.log(y) + e
    except ArithmeticError:
        t = -1.0
    except Exception:
        t = -2.0
    try:
        k = int(abs(z) * 1e15) * 1000
        big = k > 1000
    except:
        big = False
    try:
        if x > 3:
            v = (1.0, 2.0)[2]
        else:
            v = 2.0
    except IndexError:
        v = 0.5
    return inside or (t > safe_ratio(y, z) and big) or v > 1.5
