# expect: compiled
GRID = [(i, j) for i in range(4) for j in range(i, 4) if (i + j) % 2 == 0]
ROWS = ((0.0, 1.0), (2.0, 3.0, 4.0))
def is_in_constraints_grid(x, y, z):
    on_grid = any(abs(x - i) < 0.2 and abs(y - j) < 0.2 for (i, j) in GRID)
    cols = [v for row in ROWS for v in row if v != 3.0]
    on_col = any(abs(x - v) < 0.1 and y > v for v in cols)
    pairs = sum(1 for a in (x, y) for b in (y, z) if a < b)
    return on_grid or on_col or (pairs == 4 and len(GRID) == 6 and len(cols) == 4)
