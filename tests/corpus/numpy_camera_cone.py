# expect: compiled
import numpy as np

def is_in_constraints_camera(x, y, z):
    """
    Stay out of the security camera's viewing cone.
    Parameters:
    - x, y, z (float): Point coordinates.
    Returns:
    - bool: True if point is forbidden, otherwise False
    """
    cam_pos = np.array([0.0, 0.0, 2.0])      # mounted on the wall at 2 m
    view_dir = np.array([1, 0, -1])          # looks forward and down
    view_dir = view_dir / np.linalg.norm(view_dir)
    half_fov = 30.0                           # degrees
    max_range = 5.0

    p = np.array([x, y, z])
    v = p - cam_pos
    dist = np.linalg.norm(v)
    if dist > max_range:
        return False
    # behind the camera?
    if np.dot(v, -view_dir) > 0:
        return False
    u = v / dist                              # nan at the camera itself
    cos_angle = np.dot(u, view_dir)
    angle = np.rad2deg(np.arccos(np.clip(cos_angle, -1.0, 1.0)))
    if angle <= half_fov:
        return True
    return False

def get_bounding_box_camera():
    """
    Returns:
    - tuple of 6 floats (xmin, xmax, ymin, ymax, zmin, zmax)
    """
    r = 5.0
    return (0.0 - r, 0.0 + r, 0.0 - r, 0.0 + r, 2.0 - r, 2.0 + r)
