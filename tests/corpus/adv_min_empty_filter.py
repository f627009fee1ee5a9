# expect: compiled
def is_in_constraints_mf(x, y, z):
    posts = (-4.0, -1.0, 2.0, 5.0)
    try:
        d = min(abs(x - p) for p in posts if p > y)   # empty for y >= 5: ValueError
    except ValueError:
        d = 10.0
    none_left = all(p > z for p in posts if p < y)    # empty filter for y <= -4: True
    near = sum((abs(x - p) for p in posts if p < y), 0.0)
    count = sum(1 for p in posts if p > z)            # an int
    mixed = sum([1, 2.5, x > 0])                      # int + float + bool
    return (d < 1.0 and none_left) or near + count > 12.0 or mixed + z > 8.5
