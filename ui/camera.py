"""Camera math shared by the window and the tests: cursor -> world ray, orbit, drag plane.
Matrices come from ti.ui.Camera (row vectors: clip = [x, 1] V P)."""
import numpy as np


def view_projection(camera, aspect):
    return np.array(camera.get_view_matrix(), float) @ np.array(camera.get_projection_matrix(aspect), float)


def cursor_ray(camera, aspect, cursor):
    """World-space (origin, unit direction) of the ray under a cursor at (u, v) in [0, 1]^2,
    v up (GGUI's get_cursor_pos)."""
    inv = np.linalg.inv(view_projection(camera, aspect))
    x, y = 2 * cursor[0] - 1, 2 * cursor[1] - 1
    pts = []
    for z in (1.0, 0.5):              # reversed depth: 1 at the near plane
        h = np.array([x, y, z, 1.0]) @ inv
        pts.append(h[:3] / h[3])
    d = pts[1] - pts[0]
    return pts[0], d / np.linalg.norm(d)


def pick_particle(x, origin, direction, radius):
    """Index of the particle nearest the camera among those within `radius` of the ray,
    or None."""
    rel = x - origin
    t = rel @ direction
    dist = np.linalg.norm(rel - t[:, None] * direction, axis=1)
    ok = (dist < radius) & (t > 0)
    if not ok.any():
        return None
    idx = np.nonzero(ok)[0]
    return int(idx[np.argmin(t[idx])])


def drag_target(origin, direction, anchor, normal):
    """Where the cursor ray meets the plane through `anchor` with `normal` (facing the camera)."""
    denom = direction @ normal
    if abs(denom) < 1e-9:
        return anchor
    return origin + ((anchor - origin) @ normal / denom) * direction


class Orbit:
    """Camera orbiting a target: yaw, pitch, distance."""

    def __init__(self, position, target):
        self.target = np.asarray(target, float)
        d = np.asarray(position, float) - self.target
        self.distance = float(np.linalg.norm(d))
        self.yaw = float(np.arctan2(d[0], d[2]))
        self.pitch = float(np.arcsin(d[1] / self.distance))

    @property
    def position(self):
        cp = np.cos(self.pitch)
        return self.target + self.distance * np.array(
            [cp * np.sin(self.yaw), np.sin(self.pitch), cp * np.cos(self.yaw)])

    def rotate(self, dx, dy):
        self.yaw -= 3.0 * dx
        self.pitch = float(np.clip(self.pitch - 3.0 * dy, -1.5, 1.5))

    def zoom(self, factor):
        self.distance = float(np.clip(self.distance * factor, 0.2, 50.0))

    def pan(self, dx, dy):
        fwd = self.target - self.position
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, [0.0, 1.0, 0.0])
        right /= max(np.linalg.norm(right), 1e-9)
        up = np.cross(right, fwd)
        self.target = self.target - self.distance * (dx * right + dy * up)

    def to_dict(self):
        return {"yaw": self.yaw, "pitch": self.pitch, "distance": self.distance,
                "target": [float(c) for c in self.target]}

    @classmethod
    def from_dict(cls, d):
        o = cls((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
        o.yaw, o.pitch, o.distance = d["yaw"], d["pitch"], d["distance"]
        o.target = np.asarray(d["target"], float)
        return o

    def apply(self, camera):
        camera.position(*self.position)
        camera.lookat(*self.target)
        camera.up(0, 1, 0)
