# expect: compiled
# S1-style: stay out of a security camera's field of view (a pyramid frustum).
import math

def is_in_constraints_camera(x, y, z):
    cx, cy, cz = 2.0, -1.0, 2.2      # camera position
    yaw = math.radians(135.0)         # looks towards -x, +y
    pitch = math.radians(-30.0)
    fov_h, fov_v = math.radians(60.0), math.radians(45.0)
    near, far = 0.2, 6.0
    dx, dy, dz = x - cx, y - cy, z - cz
    # camera frame: forward f, left l, up u
    fx, fy, fz = math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)
    lx, ly, lz = -math.sin(yaw), math.cos(yaw), 0.0
    ux, uy, uz = fy * lz - fz * ly, fz * lx - fx * lz, fx * ly - fy * lx
    depth = dx * fx + dy * fy + dz * fz
    if depth < near or depth > far:
        return False
    side = dx * lx + dy * ly + dz * lz
    up = dx * ux + dy * uy + dz * uz
    return abs(side) <= depth * math.tan(fov_h / 2) and abs(up) <= depth * math.tan(fov_v / 2)

def get_bounding_box_camera():
    return (-4.5, 8.5, -7.5, 5.5, -3.0, 4.5)
