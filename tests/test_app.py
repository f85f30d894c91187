"""The real window: under Xvfb with the software Vulkan driver, open the app, drag the cloth
with xdotool, quit with Escape, and read from --stats that the cloth was pulled."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import scenes
from conftest import ROOT, skip_or_fail
from ui import camera as cam_mod
from ui import render



@pytest.fixture(autouse=True)
def xvfb_and_xdotool():
    if not (shutil.which("Xvfb") and shutil.which("xdotool")):
        skip_or_fail("needs Xvfb and xdotool (apt-get install xvfb xdotool)")


@pytest.fixture
def display():
    # a display number of its own for each pytest-xdist worker (gw0, gw1, ...) and process
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:] or 0)
    num = 90 + 10 * worker + os.getpid() % 10
    xvfb = subprocess.Popen(["Xvfb", f":{num}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.5)
    if xvfb.poll() is not None:
        skip_or_fail("Xvfb did not start")
    yield f":{num}"
    xvfb.terminate()
    xvfb.wait()


def lines(path):
    """The rows written so far (a row still being written is left for the next read)."""
    text = open(path).read() if os.path.exists(path) else ""
    return [json.loads(x) for x in text[: text.rfind("\n") + 1].splitlines() if x.strip()]


def window_pixel(scene, point, w, h):
    """Where a world point appears in a w x h window (pixels from the top left)."""
    vp = cam_mod.view_projection(render.make_camera(scene), w / h)
    q = np.array([*point, 1.0]) @ vp
    x, y = q[0] / q[3], q[1] / q[3]
    return int((x + 1) / 2 * w), int((1 - y) / 2 * h)


STARTUP_S = 420


def launch(display, stats, *args, rows=10):
    """Start the app under Xvfb writing --stats; once it has written `rows` rows:
    (process, env, window id). Skips where GGUI finds no Vulkan driver."""
    env = dict(os.environ, DISPLAY=display)
    p = subprocess.Popen([sys.executable, os.path.join(ROOT, "main.py"), "--stats", str(stats),
                          *args], env=env, cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # a cold kernel cache: the window's kernels take about 3 minutes to compile on two cores,
    # and an app killed before its first frame never writes them to the cache
    deadline = time.time() + STARTUP_S
    while time.time() < deadline and len(lines(stats)) < rows and p.poll() is None:
        time.sleep(0.3)
    if p.poll() is not None:
        err = p.communicate()[1]
        if "Vulkan" in err:
            skip_or_fail(f"no Vulkan driver for GGUI: {err.strip().splitlines()[-1]}")
        pytest.fail(f"the app exited early: {err}")
    wid = subprocess.run(["xdotool", "search", "--sync", "--name", "Tearcloth"], env=env,
                         capture_output=True, text=True, timeout=30).stdout.split()[0]
    return p, env, wid


def xdotool(env, *args):
    subprocess.run(["xdotool", *args], env=env, timeout=30)


def release_and_quit(env, p):
    """Let go of the left button, then quit with Escape and wait for the app to exit."""
    xdotool(env, "mouseup", "1")
    time.sleep(0.5)
    xdotool(env, "key", "Escape")
    p.wait(timeout=60)


def drag_down(env, wid, x, y, step, steps=25):
    """Press the left button at (x, y) and move it down `steps` times by `step` pixels."""
    xdotool(env, "mousemove", "--window", wid, str(x), str(y))
    time.sleep(0.3)
    xdotool(env, "mousedown", "1")
    for k in range(1, steps + 1):
        xdotool(env, "mousemove", "--window", wid, str(x), str(y + step * k))
        time.sleep(0.08)
    time.sleep(0.5)


def test_a_press_the_app_sees_late_grabs_what_lay_under_it(display, tmp_path):
    # the app stopped (a slow frame) while the button went down on the cloth and the cursor
    # moved on below it: the first frame to see the press must still grab the cloth
    stats = tmp_path / "app.jsonl"
    p, env, wid = launch(display, stats, "--width", "640", "--height", "480")
    try:
        sc = scenes.load("tear")
        bottom = np.asarray(sc.origin) + sc.size * np.asarray(sc.axis_v) + 0.5 * sc.size * np.asarray(sc.axis_u)
        x, y = window_pixel(sc, bottom + np.array([0, 0.02, 0]), 640, 480)
        xdotool(env, "mousemove", "--window", wid, str(x), str(y))
        time.sleep(0.5)
        os.kill(p.pid, signal.SIGSTOP)
        try:
            xdotool(env, "mousedown", "1")
            for k in range(1, 26):
                xdotool(env, "mousemove", "--window", wid, str(x), str(y + 8 * k))
        finally:
            os.kill(p.pid, signal.SIGCONT)
        deadline = time.time() + 60
        while lines(stats)[-1]["torn"] == 0 and time.time() < deadline and p.poll() is None:
            time.sleep(0.3)
        release_and_quit(env, p)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, p.stderr.read()
    rows = lines(stats)
    assert rows[-1]["torn"] > 0, f"no grab: largest strain {max(r['max_strain'] for r in rows):.3f}"


def test_drag_in_a_real_window_tears_the_cloth_and_replays(display, tmp_path):
    stats, rec = tmp_path / "app.jsonl", tmp_path / "input.jsonl"
    p, env, wid = launch(display, stats, "--width", "640", "--height", "480", "--record-input", str(rec))
    try:
        sc = scenes.load("tear")
        bottom = np.asarray(sc.origin) + sc.size * np.asarray(sc.axis_v) + 0.5 * sc.size * np.asarray(sc.axis_u)
        x, y = window_pixel(sc, bottom + np.array([0, 0.02, 0]), 640, 480)
        before = lines(stats)[-1]
        drag_down(env, wid, x, y, 8)
        # hold on until a frame reports the tear: a loaded machine draws few frames a second
        deadline = time.time() + 60
        while lines(stats)[-1]["torn"] == 0 and time.time() < deadline and p.poll() is None:
            time.sleep(0.3)
        pulled = lines(stats)[-1]
        release_and_quit(env, p)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, p.stderr.read()
    assert before["torn"] == 0
    rows = lines(stats)                                              # the tear scene tears
    assert pulled["torn"] > 0, (f"the drag did not tear the cloth: {len(rows)} frames, "
                                f"largest strain {max(r['max_strain'] for r in rows):.3f}")
    assert pulled["finite"]

    # the recorded input replays headless to the same motion, frame by frame
    out, replayed = tmp_path / "replay.mp4", tmp_path / "replay.jsonl"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "main.py"), "--headless", "--replay",
                        str(rec), "--out", str(out), "--stats", str(replayed), "--width", "160",
                        "--height", "120"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    live, again = lines(stats), lines(replayed)[1:]          # the replay's row 0 is the start
    assert len(live) == len(again) > 10
    skip = {"sim_ms", "render_ms"}
    for a, b in zip(live, again):
        assert {k: v for k, v in a.items() if k not in skip} == {k: v for k, v in b.items() if k not in skip}


def test_sigterm_ends_the_app_as_escape_does(display, tmp_path):
    # exit code 143, the input recording saved, and the window said what it compiled after
    # drawing the cloth once (the first frame shows before the solver compiles)
    stats, rec = tmp_path / "app.jsonl", tmp_path / "input.jsonl"
    p, env, wid = launch(display, stats, "--width", "640", "--height", "480", "--record-input", str(rec))
    try:
        p.send_signal(signal.SIGTERM)
        err = p.communicate(timeout=60)[1]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143, err
    assert "Traceback" not in err
    said = [ln for ln in err.splitlines() if ln.startswith("tearcloth:")]
    assert said[0] == "tearcloth: window: the first frame is drawn", err
    assert said[1].startswith("tearcloth: compiling the tear scene (72 x 72"), err
    head = json.loads(rec.read_text().splitlines()[0])
    assert head["frames"] >= len(lines(stats)) >= 10


def test_the_panel_figures_refresh_four_times_a_second_and_at_once_when_paused():
    """App.frame_rows: the panel's stats row (about 11 ms at 72 x 72) is taken PANEL_STATS_S
    apart while the cloth runs, at once on a frame that does not step (paused: the figures
    match the cloth shown), and every stepped frame where --stats takes the rows."""
    from types import SimpleNamespace
    from cloth import Cloth
    from helpers import small
    from ui.app import PANEL_STATS_S, App
    c = Cloth(small(scenes.load("hanging"), n=6))
    app = SimpleNamespace(stats=None, plots=None, copies=None, cloth=c, last_stats=None,
                          stats_at=0.0, stats_stale=False)

    def rows(stepped, now):
        return App.frame_rows(app, stepped, now)
    assert rows(False, 0.0) == [] and app.last_stats["frame"] == 0      # the first frame's
    c.step()
    assert rows(True, 0.5 * PANEL_STATS_S) == [] and app.last_stats["frame"] == 0
    c.step()
    assert rows(True, 1.1 * PANEL_STATS_S) == [] and app.last_stats["frame"] == 2
    c.step()
    rows(True, 1.2 * PANEL_STATS_S)
    assert app.last_stats["frame"] == 2                                 # not due yet
    rows(False, 1.3 * PANEL_STATS_S)                                    # paused: caught up
    assert app.last_stats["frame"] == 3
    rows(False, 1.4 * PANEL_STATS_S)
    assert app.stats_at == 1.3 * PANEL_STATS_S                          # nothing new to take
    app.stats = object()                                                # --stats: every frame
    c.step()
    got = rows(True, 1.41 * PANEL_STATS_S)
    assert [r["frame"] for r in got] == [4] and app.last_stats is got[0]
