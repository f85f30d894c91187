"""The app's tools in a real window (Xvfb, software Vulkan, xdotool): Tab switches the scene
(GGUI reports no digit keys), ctrl + left drag cuts the cloth through the tear model, both
recorded and replayed to the same rows; a blow-up pauses the window with the report and `r`
runs again; --stats FILE.csv writes CSV."""
import csv
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import scenes
from conftest import ROOT, skip_or_fail
from test_app import STARTUP_S, display, lines, window_pixel, xvfb_and_xdotool  # noqa: F401  (fixtures)

W, H = 640, 480


class App:
    def __init__(self, display, tmp_path, *args, first=5):
        self.env = dict(os.environ, DISPLAY=display)
        self.stats, self.rec = tmp_path / "app.jsonl", tmp_path / "input.jsonl"
        self.p = subprocess.Popen([sys.executable, os.path.join(ROOT, "main.py"), "--width", str(W),
                                   "--height", str(H), "--stats", str(self.stats),
                                   "--record-input", str(self.rec), *args],
                                  env=self.env, cwd=ROOT, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        self.wait_rows(first)                   # (test_app.py: a cold kernel cache)
        self.wid = subprocess.run(["xdotool", "search", "--sync", "--name", "Tearcloth"],
                                  env=self.env, capture_output=True, text=True,
                                  timeout=30).stdout.split()[0]

    def rows(self):
        return lines(self.stats)

    def wait_rows(self, n, timeout=STARTUP_S, since=0):     # a scene can compile on arrival
        deadline = time.time() + timeout
        while time.time() < deadline and len(self.rows()) < since + n and self.p.poll() is None:
            time.sleep(0.3)
        if self.p.poll() is not None and self.p.returncode != 0:
            err = self.p.stderr.read()
            if "Vulkan" in err:
                skip_or_fail(f"no Vulkan driver for GGUI: {err.strip().splitlines()[-1]}")
            pytest.fail(f"the app exited: {err}")

    def xd(self, *a):
        subprocess.run(["xdotool", *a], env=self.env, timeout=30)

    def key(self, *k):
        self.xd("key", "--window", self.wid, *k)
        time.sleep(0.8)

    def quit(self):
        self.key("Escape")
        self.p.wait(timeout=60)
        assert self.p.returncode == 0, self.p.stderr.read()
        return self.p.stderr.read()

    def close(self):
        if self.p.poll() is None:
            self.p.kill()


def replayed_rows(tmp_path, rec):
    out, stats = tmp_path / "replay.mp4", tmp_path / "replay.jsonl"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "main.py"), "--headless", "--replay",
                        str(rec), "--out", str(out), "--stats", str(stats), "--width", "160",
                        "--height", "120"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return lines(stats)[1:]                 # the replay's row 0 is the start


def same_rows(live, again):
    assert len(live) == len(again) > 5
    skip = {"sim_ms", "render_ms"}
    for a, b in zip(live, again):
        assert {k: v for k, v in a.items() if k not in skip} == {k: v for k, v in b.items() if k not in skip}


def test_tab_switches_scene_and_ctrl_drag_cuts_and_both_replay(display, tmp_path):
    app = App(display, tmp_path)
    try:
        assert app.rows()[-1]["scene"] == "tear"
        sc = scenes.load("tear")
        mid = np.asarray(sc.origin) + 0.55 * sc.size * np.asarray(sc.axis_v)
        left = mid + 0.25 * sc.size * np.asarray(sc.axis_u)
        right = mid + 0.75 * sc.size * np.asarray(sc.axis_u)
        (x0, y0), (x1, y1) = window_pixel(sc, left, W, H), window_pixel(sc, right, W, H)
        app.xd("mousemove", "--window", app.wid, str(x0), str(y0))
        time.sleep(0.3)
        app.xd("keydown", "ctrl")
        app.xd("mousedown", "1")
        for k in range(1, 21):
            app.xd("mousemove", "--window", app.wid, str(x0 + (x1 - x0) * k // 20), str(y0))
            time.sleep(0.06)
        # held at the end of the stroke: a busy machine's frame sees the button up before the
        # cursor's last moves, and the cut's end went uncut (5 springs under another test's
        # cold compile); then the stats rows given time to catch up
        time.sleep(0.5)
        app.xd("mouseup", "1")
        app.xd("keyup", "ctrl")
        time.sleep(0.8)
        for _ in range(20):
            if app.rows()[-1]["torn"] >= 10:
                break
            time.sleep(0.25)
        cut = app.rows()[-1]
        app.key("Tab")
        n = len(app.rows())
        app.wait_rows(5, since=n)
        switched = app.rows()[-1]
        app.xd("keydown", "--window", app.wid, "shift")   # held well before Tab: on a busy
        time.sleep(0.5)                                    # machine a quick shift+Tab arrived
        app.key("Tab")                                     # as a plain Tab
        app.xd("keyup", "--window", app.wid, "shift")
        app.wait_rows(3, since=len(app.rows()))
        for _ in range(60):     # a busy machine may take a while to build the scene again
            if app.rows()[-1]["scene"] != switched["scene"]:
                break
            time.sleep(0.25)
        back = app.rows()[-1]
        app.quit()
    finally:
        app.close()
    assert cut["scene"] == "tear" and cut["torn"] >= 10, "ctrl + drag across the sheet cut nothing"
    assert switched["scene"] == scenes.ORDER[1] and switched["torn"] == 0
    assert back["scene"] == "tear" and back["frame"] < cut["frame"]      # a fresh tear scene
    same_rows(app.rows(), replayed_rows(tmp_path, app.rec))


def test_a_blow_up_pauses_the_window_with_the_report_and_r_runs_again(display, tmp_path):
    app = App(display, tmp_path, "--scene", "hanging", "--set", "dt=0.05", "--set", "substeps=1",
              first=2)
    try:
        time.sleep(3)
        rows = app.rows()
        frozen = len(rows)
        time.sleep(2)
        assert app.p.poll() is None, "the app closed on a blow-up"
        assert len(app.rows()) == frozen, "the app went on stepping an unstable cloth"
        assert rows[-1]["frame"] < 10
        app.key("r")                    # the same step blows up again, two frames later
        app.wait_rows(2, since=frozen)
        after = app.rows()
        err = app.quit()
    finally:
        app.close()
    assert "unstable" in err and "press r to reset" in err
    assert len(after) > frozen and after[frozen]["frame"] == 1       # reset, then ran again


def test_stats_to_csv_for_scripts(tmp_path):
    out, stats = tmp_path / "a.gif", tmp_path / "rows.csv"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "main.py"), "--headless", "--scene",
                        "hanging", "--set", "n=8", "--frames", "4", "--out", str(out), "--stats",
                        str(stats), "--width", "64", "--height", "48", "--renderer", "software"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(stats)))
    assert [int(x["frame"]) for x in rows] == [0, 1, 2, 3]
    assert rows[0]["scene"] == "hanging" and float(rows[-1]["kinetic_energy"]) > 0
