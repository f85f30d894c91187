"""How long a new user waits: the app's window until the cloth is drawn and until it moves at
full speed, a headless recording's whole run and (`--only bench`, about 9 minutes) `--bench
--quick`'s, each cold (an empty Taichi cache of its own) and warm (the same command again, on
that cache):

    python -m bench.startup [--scene tear] [--frames 60] [--only app|headless|bench|tab]
    python -m bench.startup --cse [--scene tear]

--cse times the scene's first frame (as the window builds it; the cloth's own set-up kernels
not counted) on an empty cache with the lanes' kernels compiled without Taichi's whole-kernel
CSE pass (TEARCLOTH_TAICHI_CSE=0; as shipped where the frame has tearing or Provot's limit and
no self-collision pass, Lanes.skip_taichi_cse) and with it (=1), and the median of the next 40
frames of each.

"Moving at full speed" is the first frame whose `sim_ms` is within 10 % of the median of the
window's frames 20 to 60 (its warm speed). `--only tab` presses Tab in the window once each
scene has written 60 frames (not at its first frame: its warm speed needs them) and times each
scene from its Tab to full speed, cold then warm (a second app start that does the same). The app runs under Xvfb (GGUI on lavapipe) at its
default 1024 x 768; the headless run is `main.py --headless --scene S --frames N --out x.mp4`,
the benchmark `main.py --bench --quick` (both whole runs).
Each cache folder is new and removed afterwards: the user's own cache is not touched.
"""
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

import cloth  # noqa: F401  (quiet Taichi start-up: before bench.common imports taichi)
import scenes

from .common import Parser, start_xvfb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAIN = os.path.join(ROOT, "main.py")
FULL, WARM_FROM, WARM_TO = 1.10, 20, 60


class AppStart:
    """`python main.py ARGS --stats FILE` under the given environment, its stderr in a file;
    ended with Ctrl-C (SIGKILL after a minute) by end()."""

    def __init__(self, env, tmp, name, *args):
        self.stats, self.err_path = os.path.join(tmp, f"{name}.jsonl"), os.path.join(tmp, f"{name}.err")
        for p in (self.stats, self.err_path):
            if os.path.exists(p):
                os.remove(p)
        self.err = open(self.err_path, "w")
        self.t0 = time.perf_counter()
        self.proc = subprocess.Popen([sys.executable, MAIN, *args, "--stats", self.stats],
                                     env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=self.err,
                                     preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))

    def rows(self):
        """The stats rows written so far (a row still being written is left for the next call)."""
        try:
            text = open(self.stats).read()
        except OSError:
            return []
        return [json.loads(x) for x in text[: text.rfind("\n") + 1].splitlines()]

    def said(self, text):
        return text in open(self.err_path).read()

    def why(self, got):
        tail = open(self.err_path).read().strip().splitlines()
        return f"{got} of {WARM_TO} frames ({(tail or ['no message'])[-1]})"

    def end(self):
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.err.close()


def full_speed(ms):
    """(index of the first frame at full speed, the warm median) of WARM_TO frames' sim_ms."""
    warm = statistics.median(ms[WARM_FROM:WARM_TO])
    return next(k for k, m in enumerate(ms) if m <= FULL * warm), warm


def watch_app(scene, env, tmp, timeout):
    """(seconds to the first drawn frame, seconds to full speed, median sim_ms) of one app
    start, or a string saying why not."""
    app = AppStart(env, tmp, "app", "--scene", scene)
    drawn, arrived = None, []           # arrival time of each stats row
    try:
        while time.perf_counter() - app.t0 < timeout and app.proc.poll() is None:
            time.sleep(0.05)
            now = time.perf_counter() - app.t0
            if drawn is None and app.said("the first frame is drawn"):
                drawn = now
            rows = app.rows()
            arrived += [now] * (len(rows) - len(arrived))
            if len(arrived) >= WARM_TO:
                break
    finally:
        app.end()
    if len(arrived) < WARM_TO:
        return "the window wrote " + app.why(len(arrived))
    first, warm = full_speed([r["sim_ms"] for r in rows[:WARM_TO]])
    return drawn, arrived[first], warm


def watch_tab(env, tmp, timeout):
    """[(scene, seconds from its Tab to full speed)] in Tab's order from the app's first scene,
    or a string saying why not."""
    app = AppStart(env, tmp, "tab")
    order = scenes.ORDER[scenes.ORDER.index("tear"):] + scenes.ORDER[:scenes.ORDER.index("tear")]
    arrived, out, wid = [], [], None        # (row, time) of each stats row as it came
    try:
        for k, name in enumerate(order):
            pressed = time.perf_counter()
            if k:
                subprocess.run(["xdotool", "key", "--window", wid, "Tab"], env=env, timeout=30)
            t_end = time.perf_counter() + timeout
            mine = []
            while len(mine) < WARM_TO:
                if app.proc.poll() is not None or time.perf_counter() > t_end:
                    return f"{name}: " + app.why(len(mine))
                time.sleep(0.05)
                rows, now = app.rows(), time.perf_counter()
                arrived += [(r, now) for r in rows[len(arrived):]]
                mine = [(r, t) for r, t in arrived if r["scene"] == name]
            first, _ = full_speed([r["sim_ms"] for r, _ in mine])
            out.append((name, mine[first][1] - pressed))
            if wid is None:
                wid = subprocess.run(["xdotool", "search", "--sync", "--name", "Tearcloth"], env=env,
                                     capture_output=True, text=True, timeout=30).stdout.split()[0]
    finally:
        app.end()
    return out[1:]


def time_command(args, env, cwd):
    """The whole run of `python main.py ARGS` in seconds, or why it failed."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, MAIN, *args], env=env, cwd=cwd, capture_output=True,
                       text=True)
    if r.returncode:
        return f"exit code {r.returncode} ({(r.stderr.strip().splitlines() or ['no message'])[-1]})"
    return time.perf_counter() - t0


CSE_CHILD = """
import statistics, sys, time
import cloth
from cloth.runtime import init
init("cpu")
import scenes
from cloth.sim import Cloth
c = Cloth(scenes.load(sys.argv[1]), interactive=True)
t = time.perf_counter(); c.step(); first = time.perf_counter() - t
ms = []
for _ in range(40):
    t = time.perf_counter(); c.step(); ms.append(1e3 * (time.perf_counter() - t))
print(first, statistics.median(ms))
"""


def time_cse(scene, env, tmp):
    """(first frame s, warm frame ms) with the CSE pass skipped (as shipped) and kept."""
    for keep in ("0", "1"):
        cache = os.path.join(tmp, f"cache-cse-{keep}")
        r = subprocess.run([sys.executable, "-c", CSE_CHILD, scene], cwd=ROOT, capture_output=True,
                           text=True, env=dict(env, TI_OFFLINE_CACHE_FILE_PATH=cache,
                                               TEARCLOTH_TAICHI_CSE=keep, PYTHONPATH=ROOT))
        if r.returncode:
            print(f"cse {scene}: exit code {r.returncode} "
                  f"({(r.stderr.strip().splitlines() or ['no message'])[-1]})", flush=True)
            return 1
        first, ms = (float(v) for v in r.stdout.split())
        what = "kept (TEARCLOTH_TAICHI_CSE=1)" if keep == "1" else "skipped (=0)"
        print(f"{scene}, Taichi's CSE pass on the lanes' frame {what}: first frame {first:.1f} s "
              f"cold, warm frame {ms:.2f} ms", flush=True)
    return 0


def main(argv=None):
    ap = Parser(prog="python -m bench.startup", description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="tear", help="scene (default tear, the app's first)")
    ap.add_argument("--frames", type=int, default=60, help="frames of the headless run (60)")
    ap.add_argument("--only", choices=("app", "headless", "bench", "tab"),
                    help="one of the first three, or Tab through the scenes in the window")
    ap.add_argument("--timeout", type=float, default=900, help="seconds an app start may take")
    ap.add_argument("--cse", action="store_true",
                    help="the first frame's cold compile with Taichi's CSE pass skipped and kept")
    a = ap.parse_args(argv)
    if a.scene not in scenes.ORDER:
        ap.error(f"unknown scene '{a.scene}'; known: {', '.join(scenes.ORDER)}")
    if a.frames < 1:
        ap.error("--frames at least 1")
    tmp = tempfile.mkdtemp(prefix="tearcloth-startup-")
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR") or tmp)
    print(f"load: {os.getloadavg()[0]:.2f} (1-minute average) on {os.cpu_count()} cpus at the start",
          flush=True)
    failed, xvfb = 0, None
    try:
        if a.cse:
            return time_cse(a.scene, env, tmp)
        if a.only in (None, "app", "tab"):
            xvfb, display = start_xvfb(70)
            if xvfb is None:
                print(f"python -m bench.startup: {display}", file=sys.stderr)
                return 2
        for run in ("cold", "warm") if a.only == "tab" else ():
            cache = os.path.join(tmp, "cache-tab")
            got = watch_tab(dict(env, DISPLAY=display, TI_OFFLINE_CACHE_FILE_PATH=cache), tmp,
                            a.timeout)
            if isinstance(got, str):
                print(f"tab {run}: {got}", flush=True)
                return 1
            print(f"tab {run}: from each Tab to full speed: " + ", ".join(
                f"{name} {t:.1f} s" for name, t in got) + f"; slowest {max(t for _, t in got):.1f} s",
                flush=True)
        for run in ("cold", "warm") if a.only in (None, "app") else ():
            cache = os.path.join(tmp, "cache-app")
            got = watch_app(a.scene, dict(env, DISPLAY=display, TI_OFFLINE_CACHE_FILE_PATH=cache),
                            tmp, a.timeout)
            if isinstance(got, str):
                print(f"app {a.scene} {run}: {got}", flush=True)
                failed += 1
                break
            drawn = f"{got[0]:.1f} s" if got[0] is not None else "never"
            print(f"app {a.scene} {run}: cloth drawn {drawn}, moving at full speed {got[1]:.1f} s "
                  f"(sim {got[2]:.1f} ms a frame)", flush=True)
        commands = {"headless": (f"headless {a.scene} --frames {a.frames}",
                                 ["--headless", "--scene", a.scene, "--frames", str(a.frames),
                                  "--out", os.path.join(tmp, "x.mp4")]),
                    "bench": ("--bench --quick", ["--bench", "--quick"])}
        for key in [a.only] if a.only else ["headless"]:      # bench: only when asked
            if key not in commands:
                continue
            what, args = commands[key]
            cache = os.path.join(tmp, f"cache-{key}")
            for run in ("cold", "warm"):
                # from tmp: --bench writes its plot to ./recordings, not the checkout's
                got = time_command(args, dict(env, TI_OFFLINE_CACHE_FILE_PATH=cache), tmp)
                if isinstance(got, str):
                    print(f"{what} {run}: {got}", flush=True)
                    failed += 1
                    break
                print(f"{what} {run}: whole run {got:.1f} s", flush=True)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
