"""Each scene's simulation time in the app's window (under Xvfb, GGUI on the software Vulkan
driver) against its `python main.py --bench` time, one scene after the other:

    python -m bench.window [--scenes tear,hanging,...] [--frames 120] [--rounds 3]

The window's figure is the median `sim_ms` of its `--stats` rows after the first 10 frames
(the kernels compile there); the benchmark's is its median over as many frames. Each round
runs one window and one benchmark; a scene's line gives each round's ratio and their median
(on a shared machine one round's ratio of a sub-millisecond frame swings by a third). The window
plays no scripted hand: for a scene that has one (tear, rip, flap) its frames hang or lie
still where the benchmark's rip, so the two are different work and the line says so.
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

import scenes

from .common import Parser, start_xvfb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SKIP = 10           # the window's first frames compile the kernels


def stats_rows(path):
    try:
        text = open(path).read()
    except OSError:
        return []
    return [json.loads(x) for x in text[: text.rfind("\n") + 1].splitlines() if x.strip()]


def window_ms(scene, frames, env, tmp, timeout):
    """Median sim_ms of the app's window over `frames` frames after SKIP, or None."""
    stats = os.path.join(tmp, f"{scene}.jsonl")
    err_path = os.path.join(tmp, f"{scene}.err")
    if os.path.exists(stats):               # an earlier round's rows
        os.remove(stats)
    with open(err_path, "w") as err:
        # SIGINT reset: a child of a background job inherits it ignored
        proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "main.py"), "--scene", scene,
                                 "--stats", stats, "--width", "640", "--height", "480"],
                                env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + timeout
    try:
        while time.time() < deadline and proc.poll() is None and len(stats_rows(stats)) < SKIP + frames:
            time.sleep(0.5)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)          # the app stops cleanly, its rows kept
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    ms = [r["sim_ms"] for r in stats_rows(stats)[SKIP: SKIP + frames] if "sim_ms" in r]
    if not ms:
        err = open(err_path).read().strip().splitlines()
        vulkan = [ln for ln in err if "Vulkan" in ln]
        print(f"{scene}: the window wrote no frames ({(vulkan or err or ['no message'])[-1]})")
        return None
    return statistics.median(ms), len(ms)


def bench_ms(scene, frames, env, tmp):
    out = os.path.join(tmp, f"{scene}.json")
    r = subprocess.run([sys.executable, os.path.join(ROOT, "main.py"), "--bench", "--scene",
                        scene, "--frames", str(frames), "--json", out], env=env, cwd=ROOT,
                       capture_output=True, text=True)
    if r.returncode != 0:
        print(f"{scene}: --bench failed: {(r.stderr.strip().splitlines() or ['no message'])[-1]}")
        return None
    return json.load(open(out))["ms_per_frame"]


def main(argv=None):
    ap = Parser(prog="python -m bench.window", description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(scenes.ORDER),
                    help="comma-separated scene names (default: every scene)")
    ap.add_argument("--frames", type=int, default=120, help="frames timed in each (default 120)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="window and benchmark runs a scene, alternated (default 3)")
    ap.add_argument("--timeout", type=float, default=300, help="seconds a window may take")
    a = ap.parse_args(argv)
    names = [s for s in a.scenes.split(",") if s]
    if a.rounds < 1 or a.frames < 1:
        ap.error("--rounds and --frames at least 1")
    for s in names:
        if s not in scenes.ORDER:
            ap.error(f"unknown scene '{s}'; known: {', '.join(scenes.ORDER)}")
    xvfb, display = start_xvfb(50)
    if xvfb is None:
        print(f"python -m bench.window: {display}", file=sys.stderr)
        return 2
    tmp = tempfile.mkdtemp(prefix="tearcloth-window-")
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR") or tmp)
    failed = 0
    try:
        for s in names:
            got = []
            for _ in range(a.rounds):
                win = window_ms(s, a.frames, dict(env, DISPLAY=display), tmp, a.timeout)
                ref = bench_ms(s, a.frames, env, tmp) if win is not None else None
                if win is None or ref is None:
                    break
                got.append((win[0], ref, win[1]))
            if len(got) < a.rounds:
                failed += 1
                continue
            hand = " (the benchmark's frames include its scripted hand, the window's do not)" \
                if scenes.load(s).drags else ""
            rounds = ", ".join(f"{w:.2f} / {r:.2f} ms = {w / r:.2f}x" for w, r, _ in got)
            ratio = statistics.median(w / r for w, r, _ in got)
            print(f"{s}: window sim / --bench, medians of {got[0][2]} frames: {rounds}; "
                  f"median ratio {ratio:.2f}x{hand}", flush=True)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        xvfb.terminate()
        xvfb.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
