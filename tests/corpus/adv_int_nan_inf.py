# expect: compiled
def is_in_constraints_in(x, y, z):
    big = x * 1e308 * 10.0 - y * 1e308 * 10.0   # +-inf, or nan (inf - inf)
    try:
        n = int(big)          # inf: OverflowError; nan: ValueError, not caught here
    except OverflowError:
        n = 0
    other = z * 1e308 * 10.0 - x * 1e308 * 10.0
    try:
        f = round(other)      # nan: ValueError (caught); inf: OverflowError (not)
    except ValueError:
        f = 2
    return n + f > 1
