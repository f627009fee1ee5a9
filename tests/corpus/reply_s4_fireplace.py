# expect: compiled
import math

def is_in_constraints_fireplace(x, y, z):
    """
    Check if the input satisfies constraints.
    Parameters:
    - x, y, z (float): Point coordinates.
    Returns:
    - bool: True if point is forbidden, otherwise False
    """
    # Fireplace parameters
    fireplace_x, fireplace_y, fireplace_z = 0.5, 1.10, 0.0
    H_0 = 1000.0      # heat intensity
    alpha = 0.5       # dissipation factor
    H_safe = 50.0     # intensity threshold
    d_safe = 0.5      # distance threshold
    # Hemispherical model: heat radiates into the half-space above the floor
    if z < fireplace_z:
        return False
    distance = math.sqrt((x - fireplace_x) ** 2 + (y - fireplace_y) ** 2 + (z - fireplace_z) ** 2)
    if distance < d_safe:
        return True
    # Heat intensity of a hemispherical source, reduced by dissipation
    heat_intensity = H_0 / (4 * math.pi * distance ** 2) * (1 - alpha)
    return heat_intensity > H_safe

def get_bounding_box_fireplace():
    """
    Returns:
    - tuple of 6 floats (xmin, xmax, ymin, ymax, zmin, zmax) containing every forbidden point
    """
    # Radius where the intensity falls to H_safe: H_0 (1 - alpha) / (4 pi r^2) = H_safe
    r = max(math.sqrt(1000.0 * (1 - 0.5) / (4 * math.pi * 50.0)), 0.5)
    return (0.5 - r, 0.5 + r, 1.10 - r, 1.10 + r, 0.0, r)
