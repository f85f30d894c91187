"""Picking: cursor -> ray for a known camera and window, ray -> triangle -> particle."""
import numpy as np

import scenes
from cloth import Cloth
from helpers import small, small_tear
from ui import camera as cam_mod
from ui import render


def project(scene, point, aspect):
    vp = cam_mod.view_projection(render.make_camera(scene), aspect)
    q = np.array([*point, 1.0]) @ vp
    return (q[0] / q[3] + 1) / 2, (q[1] / q[3] + 1) / 2      # GGUI cursor coordinates, y up


def test_cursor_ray_passes_through_the_projected_point():
    sc = small_tear()
    cam = render.make_camera(sc)
    target = np.array([0.2, 1.1, 0.0])
    u, v = project(sc, target, 4 / 3)
    o, d = cam_mod.cursor_ray(cam, 4 / 3, (u, v))
    assert np.allclose(o + ((target - o) @ d) * d, target, atol=1e-6)
    assert np.allclose(o, sc.camera[0], atol=0.15)            # from the eye, near plane


def test_pick_returns_the_particle_under_the_cursor_and_none_on_a_miss():
    sc = small(small_tear(), n=16)
    c = Cloth(sc)
    cam = render.make_camera(sc)
    for uv in [(0.5, 0.5), (0.25, 0.8), (0.9, 0.3)]:
        p = c.particle_at(*uv)
        cursor = project(sc, c.positions()[p] + np.array([0.01, -0.01, 0]), 1024 / 768)
        o, d = cam_mod.cursor_ray(cam, 1024 / 768, cursor)
        assert c.pick(o, d) == p
    o, d = cam_mod.cursor_ray(cam, 1024 / 768, (0.02, 0.98))     # top-left corner: sky
    assert c.pick(o, d) is None


def test_pick_takes_the_nearer_of_two_layers():
    sc = small(scenes.load("drape"), n=8, mass=64.0, jitter=0.0)
    c = Cloth(sc)
    x = c.positions().copy()
    ij = c.top.grid_ij
    fold = ij[:, 0] >= 4                   # fold the far half over the near half, 0.2 m above
    mirror = [c.particle_at((7 - i) / 7, j / 7) for i, j in ij[fold]]
    x[fold] = x[mirror] + np.array([0.0, 0.2, 0.0], np.float32)
    c.x.from_numpy(x)
    o, d = x[c.particle_at(2 / 7, 3 / 7)] + np.array([0.004, 1.0, 0.003]), np.array([0.0, -1.0, 0.0])
    p = c.pick(o, d)
    assert p is not None and fold[p]       # the upper layer, not the one below it
    assert np.allclose(x[p][[0, 2]], o[[0, 2]], atol=sc.spacing)
