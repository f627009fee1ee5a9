# expect: compiled
import math
def is_in_constraints_box(x, y, z):
    return -1 < x < 1 and -1 < y < 1 and 0 < z < 1
if __name__ == "__main__":
    print(is_in_constraints_box(0, 0, 0.5))
