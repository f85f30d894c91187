"""Soak benchmark: resident memory of a long run, headless (GGUI offscreen and the software
renderer) and in the app's window (under Xvfb), read from /proc while the run goes on:

    python -m bench.soak [--frames 3000] [--scene tear] [--stock] [--only headless-ggui,...]

--stock runs Taichi's own GGUI shaders (no ui/ggui_fix.py) to show the leak it removes.
Prints one line a run: RSS at frames 300, 1000 and the last, and the growth in between.
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

from .common import Parser, start_xvfb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MARKS = (300, 1000)


def rss_mb(pid):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def rows(path):
    try:
        with open(path) as f:
            return sum(1 for line in f if line.strip())
    except OSError:
        return 0


def watch(proc, stats, frames, marks, timeout):
    """RSS (MB) at each mark (frames done, from the stats file) and at the end."""
    got, deadline = {}, time.time() + timeout
    want = sorted(set(marks) | {frames})
    while proc.poll() is None and time.time() < deadline and len(got) < len(want):
        n = rows(stats)
        for m in want:
            if m not in got and n >= m:
                got[m] = rss_mb(proc.pid)
        time.sleep(0.05)
    return got


def run(kind, scene, frames, stock, tmp, timeout):
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR") or tmp)
    if stock:
        env["TEARCLOTH_STOCK_GGUI"] = "1"
    stats = os.path.join(tmp, f"{kind}.jsonl")
    cmd = [sys.executable, os.path.join(ROOT, "main.py"), "--scene", scene, "--stats", stats]
    xvfb = None
    if kind == "app":
        if not shutil.which("xdotool"):
            return None, "needs Xvfb and xdotool"
        xvfb, display = start_xvfb(70)
        if xvfb is None:
            return None, display
        env["DISPLAY"] = display
        cmd += ["--width", "640", "--height", "480"]
    else:
        renderer = kind.split("-")[1]
        cmd += ["--headless", "--frames", str(frames), "--renderer", renderer,
                "--out", os.path.join(tmp, f"{kind}.mp4"), "--width", "320", "--height", "240"]
    proc = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        got = watch(proc, stats, frames, MARKS, timeout)
    finally:
        if kind == "app" and proc.poll() is None:
            subprocess.run(["xdotool", "key", "Escape"], env=env, timeout=30)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
        elif proc.poll() is None:
            proc.kill()
        if xvfb is not None:
            xvfb.terminate()
    return got, None


def main(argv=None):
    ap = Parser(prog="python -m bench.soak", description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=3000)
    ap.add_argument("--scene", default="tear")
    ap.add_argument("--stock", action="store_true", help="Taichi's shaders: the leak as it was")
    ap.add_argument("--only", default="headless-ggui,headless-software,app")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        os.chmod(tmp, 0o700)
        for kind in a.only.split(","):
            got, why = run(kind, a.scene, a.frames, a.stock, tmp, timeout=40 * a.frames / 60 + 300)
            if got is None:
                print(f"{kind}: skipped ({why})")
                continue
            marks = [m for m in (300, 1000, a.frames) if m in got]
            line = ", ".join(f"frame {m}: {got[m]:.0f} MB" for m in marks)
            last = max(got) if got else None
            grow = (got[last] - got[300]) if 300 in got and last else None
            print(f"{kind}{' (stock shaders)' if a.stock else ''}, {a.scene}: {line}"
                  + (f"; grew {grow:+.1f} MB from frame 300 to {last}" if grow is not None else
                     "; ended early"), flush=True)
            out.append({"run": kind, "scene": a.scene, "stock": a.stock, "rss_mb": got})
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
