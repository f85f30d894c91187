"""The window with --compare, under Xvfb: a real mouse drag on the right-hand copy reaches both
copies as the same particle and target, so two copies with the same settings stay identical
row by row while the drag tears them."""
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import scenes
from conftest import ROOT
from tests.test_app import display, lines, pytestmark  # noqa: F401  (the Xvfb fixture)
from ui import camera as cam_mod
from ui import render
from ui.compare import Copies, widen

W, H = 640, 480


def pixel(camera, point):
    q = np.array([*point, 1.0]) @ cam_mod.view_projection(camera, W / H)
    return int((q[0] / q[3] + 1) / 2 * W), int((1 - q[1] / q[3]) / 2 * H)


def test_a_drag_on_one_copy_in_the_window_drives_both(display, tmp_path):
    stats = tmp_path / "app.jsonl"
    env = dict(os.environ, DISPLAY=display)
    p = subprocess.Popen([sys.executable, os.path.join(ROOT, "main.py"), "--width", str(W),
                          "--height", str(H), "--stats", str(stats), "--set", "n=16",
                          "--compare", "ks=30", "--compare", "ks=30"],
                         env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and len(lines(stats)) < 20 and p.poll() is None:
            time.sleep(0.3)
        if p.poll() is not None:
            err = p.communicate()[1]
            if "Vulkan" in err:
                pytest.skip(f"no Vulkan driver for GGUI: {err.strip().splitlines()[-1]}")
            pytest.fail(f"the app exited early: {err}")
        wid = subprocess.run(["xdotool", "search", "--sync", "--name", "Tearcloth"], env=env,
                             capture_output=True, text=True, timeout=30).stdout.split()[0]
        # where the app draws copy 2's bottom middle (the same placement and camera)
        sc = scenes.load("tear").with_overrides(["n=16"])
        cp = Copies(sc, [["ks=30"], ["ks=30"]])
        cam = render.make_camera(sc)
        widen(cam, sc, cp, W / H)
        bottom = np.asarray(sc.origin) + sc.size * np.asarray(sc.axis_v) + 0.5 * sc.size * np.asarray(sc.axis_u)
        x, y = pixel(cam, bottom + cp.offsets[1] + np.array([0, 0.03, 0]))
        xd = lambda *a: subprocess.run(["xdotool", *a], env=env, timeout=30)  # noqa: E731
        xd("mousemove", "--window", wid, str(x), str(y))
        time.sleep(0.3)
        xd("mousedown", "1")
        for k in range(1, 26):
            xd("mousemove", "--window", wid, str(x), str(y + 6 * k))
            time.sleep(0.08)
        time.sleep(0.5)
        xd("mouseup", "1")
        time.sleep(0.5)
        xd("key", "Escape")
        p.wait(timeout=60)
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
