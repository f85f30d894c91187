"""What every benchmark shares: the machine's description, frame timing after a warm-up that
compiles every kernel, and interleaved timing (a frame of each cloth in turn, so drift on a
shared machine hits them all alike)."""
import argparse
import gc
import os
import platform
import statistics
import sys
import time

import numpy as np
import taichi as ti

from cloth.script import DragScript


def machine():
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(),
            "taichi": ".".join(str(v) for v in ti.__version__)}


def time_frames(cloth, frames, warmup=3, profile=False):
    """Per-frame wall times (ms) of cloth.step(), synchronised, after `warmup` frames; with
    `profile` (Taichi started with kernel_profiler) the kernel profile of the timed frames."""
    # cloths dropped earlier are freed by the cyclic collector whenever it runs, and freeing a
    # cloth's fields makes Taichi compile the live kernels again (about a second): now,
    # before the warm-up frames, not in a timed one
    gc.collect()
    script = DragScript(cloth, cloth.scene.drags)
    times = []
    for k in range(warmup + frames):
        if profile and k == warmup:
            ti.sync()
            ti.profiler.clear_kernel_profiler_info()
        script.before_frame()
        t0 = time.perf_counter()
        cloth.step()
        ti.sync()
        if k >= warmup:
            times.append(1e3 * (time.perf_counter() - t0))
    if profile:
        ti.profiler.print_kernel_profiler_info()
    return times


def shape_after(cloth, seconds):
    """Mean height and spread (RMS distance from the centroid) of the cloth after `seconds`."""
    while cloth.time < seconds - 1e-9:
        cloth.step()
    x = cloth.positions().astype(np.float64)
    return float(x[:, 1].mean()), float(np.sqrt(((x - x.mean(0)) ** 2).sum(1).mean()))


def interleaved(cloths, rounds):
    """Median ms per frame of each cloth, timed a frame of each in turn (so drift on a shared
    machine hits all of them alike), after a warm-up frame each."""
    times = {k: [] for k in cloths}
    for c in cloths.values():
        c.step()
    ti.sync()
    for _ in range(rounds):
        for k, c in cloths.items():
            t0 = time.perf_counter()
            c.step()
            ti.sync()
            times[k].append(1e3 * (time.perf_counter() - t0))
    return {k: statistics.median(v) for k, v in times.items()}


def start_xvfb(base):
    """A virtual screen for the app's window, display base + pid % 20: (Xvfb process, display),
    or (None, why) where it does not start."""
    import shutil
    import subprocess
    if not shutil.which("Xvfb"):
        return None, "needs Xvfb (apt-get install xvfb mesa-vulkan-drivers)"
    display = ":" + str(base + os.getpid() % 20)
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.5)
    if xvfb.poll() is not None:
        return None, f"Xvfb did not start on {display}"
    return xvfb, display


class Parser(argparse.ArgumentParser):
    """A bench tool's options: a mistake is one line and exit code 2 (as main.py's)."""
    def error(self, message):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def run_tool(main, *args):
    """Run a `python -m bench.NAME` tool on the CPU the way main.py runs a mode: an unstable
    simulation is one line and exit code 1, a bad scene value exit code 2, Ctrl-C exit code
    130, SIGTERM 143 (ended as Ctrl-C ends it), never a traceback."""
    from cloth import Unstable
    from cloth.runtime import end_cleanly_on_sigterm, exit_code, init
    from cloth.scene import SceneError
    end_cleanly_on_sigterm()
    try:
        init("cpu")
        code = main(*args)
    except SceneError as e:         # a bad --set: one line, as main.py says it
        print(f"{sys.argv[0]}: {e}", file=sys.stderr)
        code = 2
    except Unstable as e:
        print(f"{sys.argv[0]}: {e}", file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        code = 130
    sys.exit(exit_code(code or 0))
