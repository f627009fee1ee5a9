# expect: compiled
def is_in_constraints_fireplace(x, y, z):
    """
    Check if the input satisfies constraints.
    """
    fireplace_x, fireplace_y, fireplace_z = 0.5, 1.10, 0.0
    fireplace_length, fireplace_width, fireplace_height = 1.0, 0.4, 1.0
    H_0 = 1000
    alpha = 0.5
    H_safe = 50
    d_safe = 0.5
    distance = ((x - fireplace_x) ** 2 + (y - fireplace_y) ** 2 + (z - fireplace_z) ** 2) ** 0.5
    # Calculate heat intensity using hemispherical model
    heat_intensity = H_0 / (4 * 3.14159 * (distance ** 2)) * (1 - alpha)
    within_fireplace = (
      abs(x - fireplace_x) <= fireplace_length / 2 and
      abs(y - fireplace_y) <= fireplace_width / 2 and
      abs(z - fireplace_z) <= fireplace_height / 2 )
    return within_fireplace or heat_intensity > H_safe or distance < d_safe
