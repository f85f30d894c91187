"""The window with --compare, under Xvfb: a real mouse drag on the right-hand copy reaches both
copies as the same particle and target, so two copies with the same settings stay identical
row by row while the drag tears them."""

import numpy as np

import scenes
from tests.test_app import display, drag_down, launch, lines, release_and_quit, xvfb_and_xdotool  # noqa: F401
from helpers import small_tear
from ui import camera as cam_mod
from ui import render
from ui.compare import Copies, widen

W, H = 640, 480


def pixel(camera, point):
    q = np.array([*point, 1.0]) @ cam_mod.view_projection(camera, W / H)
    return int((q[0] / q[3] + 1) / 2 * W), int((1 - q[1] / q[3]) / 2 * H)


def test_a_drag_on_one_copy_in_the_window_drives_both(display, tmp_path):
    stats = tmp_path / "app.jsonl"
    p, env, wid = launch(display, stats, "--width", str(W), "--height", str(H), "--set", "n=16",
                         "--compare", "ks=30", "--compare", "ks=30", rows=20)
    try:
        # where the app draws copy 2's bottom middle (the same placement and camera)
        sc = small_tear().with_overrides(["n=16"])
        cp = Copies(sc, [["ks=30"], ["ks=30"]])
        cam = render.make_camera(sc)
        widen(cam, sc, cp, W / H)
        bottom = np.asarray(sc.origin) + sc.size * np.asarray(sc.axis_v) + 0.5 * sc.size * np.asarray(sc.axis_u)
        x, y = pixel(cam, bottom + cp.offsets[1] + np.array([0, 0.03, 0]))
        drag_down(env, wid, x, y, 6)
        release_and_quit(env, p)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, p.stderr.read()
    rows = lines(stats)
    a = [r for r in rows if r["copy"] == 0]
    b = [r for r in rows if r["copy"] == 1]
    assert len(a) == len(b) > 20
    assert b[-1]["torn"] > 0, "the drag did not reach the right-hand copy"
    skip = {"copy", "sim_ms", "render_ms"}
    for ra, rb in zip(a, b):          # mirrored: the left copy moved exactly as the right one
        assert {k: v for k, v in ra.items() if k not in skip} == {k: v for k, v in rb.items() if k not in skip}
