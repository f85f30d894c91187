"""Each scene in the app's window (under Xvfb, GGUI on the software Vulkan driver): its simulation
time against its `python main.py --bench` time, and its render time against the floor, a
minimal GGUI program drawing a mesh of the same size in a window of the same size
(bench/ggui_floor.py); then the same render figures for --compare with three copies, --plots,
and the headless recorder with each renderer:

    python -m bench.window [--scenes tear,hanging,...] [--frames 120] [--rounds 3]
                           [--width 1024 --height 768] [--no-extras]

The window's figures are the medians of `sim_ms` and `render_ms` in its `--stats` rows after
the first 10 frames (the kernels compile there); `render_ms` is the frame's drawing (the mesh
update, the draw, the panel, show()), not its stats row. Each round runs one window, one
benchmark and one floor; a line gives each round's ratio and their median (on a shared machine
one round's ratio of a sub-millisecond frame swings by a third). The window plays no scripted
hand: for a scene that has one (tear, rip, flap, fray) its frames hang or lie still where the
benchmark's rip, so the two are different work and the line says so. The floor is stock GGUI
(its shaders and a point light); each render line also gives, once, the floor drawn the way this
project now draws (bench.ggui_floor --patched), which leaves out GGUI's per-pixel light.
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


def window_rows(args, frames, env, tmp, timeout, size):
    """The app's `--stats` rows for `frames` frames after SKIP (copy 0's where there are
    copies), or None with a line saying why."""
    stats = os.path.join(tmp, "window.jsonl")
    err_path = os.path.join(tmp, "window.err")
    if os.path.exists(stats):               # an earlier run's rows
        os.remove(stats)
    with open(err_path, "w") as err:
        # SIGINT reset: a child of a background job inherits it ignored
        proc = subprocess.Popen([sys.executable, os.path.join(ROOT, "main.py"), *args,
                                 "--stats", stats, "--width", str(size[0]), "--height", str(size[1])],
                                env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))

    def mine():
        return [r for r in stats_rows(stats) if r.get("copy", 0) == 0]
    deadline = time.time() + timeout
    try:
        while time.time() < deadline and proc.poll() is None and len(mine()) < SKIP + frames:
            time.sleep(0.5)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)          # the app stops cleanly, its rows kept
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    rows = [r for r in mine()[SKIP: SKIP + frames] if "sim_ms" in r]
    if len(rows) < frames:
        err = open(err_path).read().strip().splitlines()
        vulkan = [ln for ln in err if "Vulkan" in ln]
        print(f"{' '.join(args)}: the window wrote {len(rows) or 'no'} of {frames} frames "
              f"(exit code {proc.returncode}: {(vulkan or err or ['no message'])[-1]})")
        return None
    return rows


def median_of(rows, key):
    return statistics.median(r[key] for r in rows)


def bench_ms(scene, frames, env, tmp):
    out = os.path.join(tmp, f"{scene}.json")
    r = subprocess.run([sys.executable, os.path.join(ROOT, "main.py"), "--bench", "--scene",
                        scene, "--frames", str(frames), "--json", out], env=env, cwd=ROOT,
                       capture_output=True, text=True)
    if r.returncode != 0:
        print(f"{scene}: --bench failed: {(r.stderr.strip().splitlines() or ['no message'])[-1]}")
        return None
    return json.load(open(out))["ms_per_frame"]


def floor_ms(n, copies, size, frames, env, tmp, offscreen=False, patched=False):
    """bench.ggui_floor's median ms a frame for `copies` n x n meshes, or None."""
    out = os.path.join(tmp, "floor.json")
    r = subprocess.run([sys.executable, "-m", "bench.ggui_floor", "--n", str(n), "--copies",
                        str(copies), "--width", str(size[0]), "--height", str(size[1]),
                        "--frames", str(frames), "--json", out] + ["--offscreen"] * offscreen
                       + ["--patched"] * patched,
                       env=env, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        print(f"the floor failed: {(r.stderr.strip().splitlines() or ['no message'])[-1]}")
        return None
    return json.load(open(out))["ms_per_frame"]


def headless_rows(scene, renderer, frames, env, tmp, size):
    """The recorder's `--stats` rows after SKIP (no hand: --set drags off is not a parameter,
    so the scene's own), or None."""
    stats, out = os.path.join(tmp, "headless.jsonl"), os.path.join(tmp, "headless.mp4")
    r = subprocess.run([sys.executable, os.path.join(ROOT, "main.py"), "--headless", "--scene", scene,
                        "--frames", str(SKIP + frames), "--out", out, "--stats", stats,
                        "--renderer", renderer, "--width", str(size[0]), "--height", str(size[1])],
                       env=env, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        print(f"{scene} --headless --renderer {renderer}: "
              f"{(r.stderr.strip().splitlines() or ['no message'])[-1]}")
        return None
    return stats_rows(stats)[SKIP:]


def rounds_line(label, what, got):
    """`label: what, medians of N frames: a / b ms = rx, ...; median ratio rx`."""
    rounds = ", ".join(f"{w:.2f} / {r:.2f} ms = {w / r:.2f}x" for w, r, _ in got)
    ratio = statistics.median(w / r for w, r, _ in got)
    return f"{label}: {what}, medians of {got[0][2]} frames: {rounds}; median ratio {ratio:.2f}x"


def main(argv=None):
    ap = Parser(prog="python -m bench.window", description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(scenes.ORDER),
                    help="comma-separated scene names (default: every scene)")
    ap.add_argument("--frames", type=int, default=120, help="frames timed in each (default 120)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="window, benchmark and floor runs a scene, alternated (default 3)")
    ap.add_argument("--width", type=int, default=1024, help="window width (default 1024, the app's)")
    ap.add_argument("--height", type=int, default=768, help="window height (default 768)")
    ap.add_argument("--no-extras", action="store_true",
                    help="leave out --compare (three copies), --plots and the headless recorder")
    ap.add_argument("--timeout", type=float, default=300, help="seconds a window may take")
    a = ap.parse_args(argv)
    names = [s for s in a.scenes.split(",") if s]
    if a.rounds < 1 or a.frames < 1:
        ap.error("--rounds and --frames at least 1")
    if not (64 <= a.width <= 4096 and 64 <= a.height <= 4096) or a.width % 2 or a.height % 2:
        ap.error("--width and --height: even, 64 to 4096 pixels")
    for s in names:
        if s not in scenes.ORDER:
            ap.error(f"unknown scene '{s}'; known: {', '.join(scenes.ORDER)}")
    xvfb, display = start_xvfb(50)
    if xvfb is None:
        print(f"python -m bench.window: {display}", file=sys.stderr)
        return 2
    tmp = tempfile.mkdtemp(prefix="tearcloth-window-")
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR") or tmp)
    shown = dict(env, DISPLAY=display)
    size = (a.width, a.height)
    where = f"{a.width} x {a.height}"
    failed = 0

    def window_against_floor(label, args, n, copies):
        """Rounds of (window rows, floor): the render line; the window's rows of each round."""
        got, runs = [], []
        for _ in range(a.rounds):
            rows = window_rows(args, a.frames, shown, tmp, a.timeout, size)
            floor = floor_ms(n, copies, size, a.frames, shown, tmp) if rows else None
            if floor is None:
                return None
            runs.append(rows)
            got.append((median_of(rows, "render_ms"), floor, len(rows)))
        mesh = f"{copies} x " * (copies > 1) + f"{n} x {n} mesh"
        patched = floor_ms(n, copies, size, a.frames, shown, tmp, patched=True)
        also = "" if patched is None else (
            f" (the floor with this project's shaders and vertex lighting, once: {patched:.2f} ms, "
            f"the window {statistics.median(w for w, _, _ in got) / patched:.2f}x it)")
        print(rounds_line(label, f"window render / GGUI floor ({mesh}, {where})", got) + also,
              flush=True)
        return runs

    try:
        for s in names:
            sc = scenes.load(s)
            got = []
            runs = window_against_floor(s, ["--scene", s], sc.n, 1)
            for rows in runs or ():
                ref = bench_ms(s, a.frames, env, tmp)
                if ref is None:
                    break
                got.append((median_of(rows, "sim_ms"), ref, len(rows)))
            if len(got) < a.rounds:
                failed += 1
                continue
            hand = " (the benchmark's frames include its scripted hand, the window's do not)" \
                if sc.drags else ""
            print(rounds_line(s, "window sim / --bench", got) + hand, flush=True)
        if not a.no_extras:
            s, n = names[0], scenes.load(names[0]).n
            three = ["--compare", "kd=0.01", "--compare", "kd=0.05", "--compare", "kd=0.2"]
            for label, args, copies in ((f"{s} --compare x3", ["--scene", s] + three, 3),
                                        (f"{s} --plots", ["--scene", s, "--plots"], 1)):
                if window_against_floor(label, args, n, copies) is None:
                    failed += 1
            small = (640, 480)              # the recorder's default size
            floor = floor_ms(n, 1, small, a.frames, shown, tmp, offscreen=True)
            for renderer in ("ggui", "software"):
                rows = headless_rows(s, renderer, a.frames, shown if renderer == "ggui" else env,
                                     tmp, small)
                if rows is None or floor is None:
                    failed += 1
                    continue
                ms = median_of(rows, "render_ms")
                print(f"{s} --headless --renderer {renderer}: render {ms:.2f} ms a frame, the "
                      f"GGUI floor offscreen ({n} x {n} mesh, 640 x 480) {floor:.2f} ms = "
                      f"{ms / floor:.2f}x, medians of {len(rows)} frames", flush=True)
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
