# expect: refused: import of os
import os
def is_in_constraints_o(x, y, z):
    return x > 0
