# expect: refused: may be unbound
def is_in_constraints_ad(x, y, z):
    e = x + y
    try:
        q = 1.0 / int(z)
    except ZeroDivisionError as e:   # Python deletes e when the handler ends
        q = 0.0
    return e > q                      # UnboundLocalError where the handler ran
