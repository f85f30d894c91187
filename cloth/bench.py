"""Benchmarks. `bench_scene` times one scene's simulation alone (no rendering): a warm-up
that compiles every kernel, then the median over timed frames."""
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np
import taichi as ti

from .script import DragScript
from .sim import Cloth

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE_TIMER = os.path.join(ROOT, "tools", "time_taichi_example.py")


def machine():
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(),
            "taichi": ".".join(str(v) for v in ti.__version__)}


def time_frames(cloth, frames, warmup=3):
    """Per-frame wall times (ms) of cloth.step(), synchronised, after `warmup` frames."""
    script = DragScript(cloth, cloth.scene.drags)
    times = []
    for k in range(warmup + frames):
        script.before_frame()
        t0 = time.perf_counter()
        cloth.step()
        ti.sync()
        if k >= warmup:
            times.append(1e3 * (time.perf_counter() - t0))
    return times


def shape_after(cloth, seconds):
    """Mean height and spread (RMS distance from the centroid) of the cloth after `seconds`."""
    while cloth.time < seconds - 1e-9:
        cloth.step()
    x = cloth.positions().astype(np.float64)
    return float(x[:, 1].mean()), float(np.sqrt(((x - x.mean(0)) ** 2).sum(1).mean()))


def bench_scene(sc, arch, frames=60, json_path=None, compare_example=False, seed=0, out=sys.stdout):
    cl = Cloth(sc, seed=seed)
    times = time_frames(cl, frames)
    ms = statistics.median(times)
    row = {"scene": sc.name, "integrator": sc.integrator, "arch": arch, "n": sc.n,
           "substeps_per_frame": sc.substeps, "ms_per_frame": ms, "frames": frames,
           "particles": cl.particle_count, "springs": cl.spring_count,
           "ms_per_frame_p10_p90": [float(np.percentile(times, 10)), float(np.percentile(times, 90))],
           "machine": machine()}
    print(f"{sc.name}: {ms:.2f} ms per frame (median of {frames}; 10-90%: "
          f"{row['ms_per_frame_p10_p90'][0]:.2f}-{row['ms_per_frame_p10_p90'][1]:.2f}), "
          f"{sc.substeps} substeps, {cl.particle_count} particles, {cl.spring_count} springs, arch={arch}",
          file=out)
    if compare_example:
        if sc.name != "drape":
            print("--compare-example: only the drape scene matches Taichi's example", file=out)
        else:
            row["example"] = compare_with_example(sc, frames, ms, seed, out)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(row, f, indent=2)
        print(f"wrote {json_path}", file=out)
    return 0


def compare_with_example(sc, frames, ms, seed, out):
    """Time Taichi's own cloth example (its installed kernels, run unmodified on the CPU) in a
    subprocess of this run, and compare the answer after 0.5 s."""
    res = subprocess.run([sys.executable, EXAMPLE_TIMER, "--frames", str(frames)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        print(f"could not time Taichi's example: {res.stderr.strip().splitlines()[-1:]}", file=out)
        return None
    ex = json.loads(res.stdout.strip().splitlines()[-1])
    ours = shape_after(Cloth(sc, seed=seed), 0.5)
    ex["ours_mean_height_0p5s"], ex["ours_spread_0p5s"] = ours
    ex["speedup"] = ex["ms_per_frame"] / ms
    print(f"Taichi's example: {ex['ms_per_frame']:.2f} ms per frame, {ex['substeps']} substeps "
          f"-> ours is {ex['speedup']:.2f}x its speed", file=out)
    print(f"after 0.5 s: mean height {ours[0]:.4f} m (example {ex['mean_height_0p5s']:.4f}), "
          f"spread {ours[1]:.4f} m (example {ex['spread_0p5s']:.4f})", file=out)
    return ex


def bench_study(quick=False, json_path=None, plot_path=None, out=sys.stdout):
    """The speed-versus-error study: table on stdout, JSON per the contract, plot as PNG."""
    from . import plot, study
    t0 = time.perf_counter()
    res = study.study(quick=quick, log=lambda s: print(s, file=out, flush=True))
    res["machine"] = machine()
    res["machine"]["seconds"] = time.perf_counter() - t0
    for lim in res.get("stability", []):
        print(f"stability limit of {lim['scene']} ({lim['integrator']}): predicted "
              f"{lim['predicted_dt']:.4g} s, measured {lim['measured_dt']:.4g} s", file=out)
    for name, ref in res["reference"].items():
        orders = ", ".join(f"{k} {v:.2f}" for k, v in ref.get("observed_order", {}).items())
        check = "passed" if ref.get("self_check_passed", True) else "FAILED"
        print(f"{name}: observed order {orders or '-'}; reference self-check {check}", file=out)
    if plot_path:
        m = res["machine"]
        plot.work_precision(res, plot_path, f"{m['cpus']} CPUs, {m['processor']}, taichi {m['taichi']}")
        print(f"wrote {plot_path}", file=out)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(res, f, indent=1)
        print(f"wrote {json_path}", file=out)
    print(f"study took {res['machine']['seconds']:.0f} s", file=out)
    return 0
