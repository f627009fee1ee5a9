# expect: compiled
import math

def is_in_constraints_camera(x, y, z):
    """
    Check if the input satisfies constraints.
    Parameters:
    - x, y, z (float): Point coordinates.
    Returns:
    - bool: True if point is forbidden, otherwise False
    """
    cam_x, cam_y, cam_z = 5.8, 3.8, 2.3
    yaw = math.radians(225.0)
    pitch = math.radians(-30.0)
    half_h = math.radians(90.0) / 2
    half_v = math.radians(60.0) / 2
    near, far = 0.3, 9.0
    # Camera axes: forward, left, up
    fx = math.cos(pitch) * math.cos(yaw)
    fy = math.cos(pitch) * math.sin(yaw)
    fz = math.sin(pitch)
    lx, ly, lz = -math.sin(yaw), math.cos(yaw), 0.0
    ux = fy * lz - fz * ly
    uy = fz * lx - fx * lz
    uz = fx * ly - fy * lx
    dx, dy, dz = x - cam_x, y - cam_y, z - cam_z
    depth = dx * fx + dy * fy + dz * fz
    if depth < near or depth > far:
        return False
    side = dx * lx + dy * ly + dz * lz
    up = dx * ux + dy * uy + dz * uz
    return abs(side) <= depth * math.tan(half_h) and abs(up) <= depth * math.tan(half_v)

def get_bounding_box_camera():
    """
    Returns:
    - tuple of 6 floats (xmin, xmax, ymin, ymax, zmin, zmax) containing every forbidden point
    """
    far = 9.0
    # The far plane's corners are the farthest visible points from the camera.
    reach = far * math.sqrt(1 + math.tan(math.radians(45.0)) ** 2 + math.tan(math.radians(30.0)) ** 2)
    return (5.8 - reach, 5.8 + reach, 3.8 - reach, 3.8 + reach, 2.3 - reach, 2.3 + reach)
