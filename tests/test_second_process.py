"""A cold start under Xvfb: the app's first frame compiles in a second process while the first
window draws the cloth and stays live, then the second process's window takes over
(ui/background.py), and SIGTERM to the first process then ends both as it ends a run (143, the
recording saved); Escape in the first window ends the start at once, and the second process
ends cleanly, keeping what it compiled in the cache."""
import os
import signal
import subprocess
import sys
import threading
import time

from conftest import ROOT
from test_app import display, lines, xvfb_and_xdotool  # noqa: F401  (fixtures)

TIMEOUT_S = 300


class Started:
    """`python main.py ARGS` on an empty cache of its own, with the second process left to
    decide as a user's start does ("auto"); its stderr lines as they come, with their time."""

    def __init__(self, display, tmp_path, *args):
        self.env = dict(os.environ, DISPLAY=display, TEARCLOTH_SECOND_PROCESS="auto",
                        TI_OFFLINE_CACHE_FILE_PATH=str(tmp_path / "cache"))
        self.cache = tmp_path / "cache"
        self.p = subprocess.Popen([sys.executable, os.path.join(ROOT, "main.py"), *args],
                                  env=self.env, cwd=ROOT, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True)
        self.said, self.t0 = [], time.time()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.p.stderr:             # (open until the second process ends too)
            self.said.append(line.rstrip("\n"))

    def until(self, check, what):
        deadline = time.time() + TIMEOUT_S
        while time.time() < deadline and not check():
            assert self.p.poll() is None or check(), f"exited before {what}: {self.said}"
            time.sleep(0.2)
        assert check(), f"no {what} in {TIMEOUT_S} s: {self.said}"

    def index(self, text):
        return next((k for k, line in enumerate(self.said) if text in line), None)

    def key(self, key):
        subprocess.run(["xdotool", "search", "--sync", "--name", "Tearcloth", "key", key],
                       env=self.env, timeout=30, capture_output=True)

    def escape(self):
        self.key("Escape")

    def tab_to(self, stats, scene):
        """Tab, and wait for 3 frames of the scene it brings."""
        self.key("Tab")
        self.until(lambda: sum(r["scene"] == scene for r in lines(stats)) >= 3, f"3 {scene} rows")


def test_a_cold_start_draws_while_a_second_process_compiles_then_hands_over(display, tmp_path):
    stats, rec = tmp_path / "s.jsonl", tmp_path / "r.jsonl"
    s = Started(display, tmp_path, "--scene", "hanging", "--stats", str(stats),
                "--record-input", str(rec))
    s.until(lambda: len(lines(stats)) >= 30, "30 stats rows")
    s.tab_to(stats, "drape")
    s.p.send_signal(signal.SIGTERM)         # to the first process: passed on, ends both as Ctrl-C
    assert s.p.wait(timeout=60) == 143, s.said
    s.reader.join(timeout=60)
    drawn = [k for k, line in enumerate(s.said) if "window: the first frame is drawn" in line]
    handed = s.index("window: handed over to the second process")
    assert s.index("compiles in a second process") is not None, s.said
    # the first window drew, then the second process's window drew its first frame before
    # the first window closed (the Escape test below: the first draws before the compile ends)
    assert len(drawn) == 2 and drawn[1] < handed, s.said
    words = s.said[handed].split()
    frames = int(words[words.index("frames") - 1])
    apart = float(words[words.index("apart)") - 2])
    assert frames >= 2 and apart < 5.0, s.said[handed]           # the 5 s
    # the second process is the whole run: its stats rows from frame 1, its recording
    rows = lines(stats)
    assert [r["frame"] for r in rows[:3]] == [1, 2, 3]
    assert "wrote " + str(rec) in "\n".join(s.said)
    head = open(rec).readline()
    assert '"frames": ' in head and int(head.split('"frames": ')[1].split("}")[0]) >= len(rows)
    # its first frame was timed (cold) for the next start, which runs in one process and finds
    # every kernel it needs in the cache, the scene Tab brings too: the second process
    # allocated its fields in a one-process start's order (no new kernel filed)
    assert '"cold": true' in open(s.cache / "tearcloth-compile-times.json").read()
    filed = set(s.cache.glob("*.tic"))
    stats2 = tmp_path / "s2.jsonl"
    again = Started(display, tmp_path, "--scene", "hanging", "--stats", str(stats2))
    again.until(lambda: len(lines(stats2)) >= 3, "3 stats rows")
    again.tab_to(stats2, "drape")
    again.escape()
    assert again.p.wait(timeout=60) == 0
    assert again.index("second process") is None, again.said
    assert set(s.cache.glob("*.tic")) == filed, "the one-process start compiled kernels anew"


def test_escape_while_the_second_process_compiles_ends_the_start_and_keeps_the_cache(
        display, tmp_path):
    s = Started(display, tmp_path, "--scene", "tear")    # (its frame compiles for about 20 s)
    s.until(lambda: s.index("window: the first frame is drawn") is not None, "first window")
    s.escape()
    assert s.p.wait(timeout=60) == 0
    assert s.index("ready: the tear scene") is None, s.said       # before the compile was done
    s.reader.join(timeout=TIMEOUT_S)                              # the second process ends too
    assert not s.reader.is_alive()
    # it ended as Ctrl-C ends a run (SIGTERM, at the end of the kernel it was compiling, if
    # any): Taichi writes its cache at such an end, not when a process is killed
    assert s.said[-1] == "interrupted", s.said
