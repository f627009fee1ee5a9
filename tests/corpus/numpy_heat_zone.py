# expect: compiled
import numpy as np

STOVE = (1.0, 0.5, 0.9)
SIGMA = 0.5
PEAK_TEMP = 400.0
SAFE_TEMP = 50.0

def is_in_constraints_stove(x, y, z):
    """Too hot near the stove top; hot air also collects in the hood above it."""
    if z > 2.5:
        return False
    d2 = (x - STOVE[0]) ** 2 + (y - STOVE[1]) ** 2 + (z - STOVE[2]) ** 2
    # Gaussian radiant heat (underflows to 0 far away)
    radiant = PEAK_TEMP * np.exp(-d2 / (2 * SIGMA ** 2))
    # in decibels relative to the safe temperature: -inf where radiant is 0
    level = 10 * np.log10(radiant / SAFE_TEMP)
    if level > 0.0:
        return True
    # hood plume: grows quickly with height
    r_xy = np.hypot(x - STOVE[0], y - STOVE[1])
    if r_xy < 0.4 and z > STOVE[2]:
        plume = np.e ** ((np.float64(z) - 2.0) / 0.1) + np.exp(-np.float64(r_xy) / 0.2)
        if plume > 1.5:
            return True
    return False

def get_bounding_box_stove():
    # radiant > SAFE_TEMP  <=>  d < SIGMA * sqrt(2 ln 8) ~= 1.02; 1.1 to be safe
    reach = 1.1
    return (1.0 - reach, 1.0 + reach, 0.5 - reach, 0.5 + reach, 0.9 - reach, 2.5)
