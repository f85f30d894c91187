"""One scene's simulation timed alone (python main.py --bench --scene NAME [--frames N]
[--json FILE] [--compare-example] [--profile] [--as-app]): a warm-up that compiles every kernel, then
the median over the timed frames."""
import dataclasses
import json
import statistics
import sys
import time

import numpy as np
import taichi as ti

from cloth import Cloth

from . import taichi_example
from .common import interleaved, machine, shape_after, time_frames


def bench_scene(sc, arch, frames=60, json_path=None, compare_example=False, seed=0,
                profile=False, as_app=False, out=sys.stdout):
    cl = Cloth(sc, seed=seed)
    times = time_frames(cl, frames, profile=profile)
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
            row["example"] = compare_with_example(sc, frames, seed, out)
    if as_app:
        row["as_app"] = as_the_app(sc, frames, seed, out)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(row, f, indent=2)
        print(f"wrote {json_path}", file=out)
    return 0


def as_the_app(sc, frames, seed, out):
    """The scene as declared against the scene as the window compiles it (wind and tearing
    in, so that their sliders act at once), a frame of each in turn."""
    cloths = {"declared": Cloth(sc, seed=seed), "app": Cloth(sc, seed=seed, interactive=True)}
    ms = interleaved(cloths, frames)
    print(f"as the app compiles it: {ms['app']:.2f} ms per frame ({cloths['app'].path()}) "
          f"against {ms['declared']:.2f} ms as declared ({cloths['declared'].path()}): "
          f"{ms['app'] / ms['declared']:.2f}x (medians of {frames}, interleaved)", file=out)
    return {"ms_per_frame": ms["app"], "declared_ms_per_frame": ms["declared"],
            "path": cloths["app"].path()}


def compare_with_example(sc, frames, seed, out):
    """Time Taichi's own cloth example (its installed kernels, run unmodified on the CPU) in this
    process, a frame of ours and a frame of the example in turn, so both see the same machine
    load; then compare the answer after 0.5 s."""
    try:
        ex = taichi_example.load()
    except Exception as e:    # noqa: BLE001 - an example that moved or changed in another wheel
        print(f"could not load Taichi's example: {type(e).__name__}: {e}", file=out)
        return None
    # the example shifts its cloth by a random offset: start ours at the same place
    sc = dataclasses.replace(sc, jitter=0.0, origin=ex.origin())
    ours = Cloth(sc, seed=seed)
    ex.reset()
    t_ours, t_ex = [], []
    for k in range(3 + frames):
        t0 = time.perf_counter()
        ours.step()
        ti.sync()
        t1 = time.perf_counter()
        ex.frame()
        ti.sync()
        t2 = time.perf_counter()
        if k >= 3:
            t_ours.append(1e3 * (t1 - t0))
            t_ex.append(1e3 * (t2 - t1))
    mine, theirs = statistics.median(t_ours), statistics.median(t_ex)
    shape, ex_shape = shape_after(Cloth(sc, seed=seed), 0.5), ex.shape_after(0.5)
    res = {"ms_per_frame": theirs, "ours_ms_per_frame": mine, "substeps": ex.substeps,
           "n": ex.n, "frames": frames, "speedup": theirs / mine,
           "speedup_paired_median": statistics.median(e / o for e, o in zip(t_ex, t_ours)),
           "mean_height_0p5s": ex_shape[0], "spread_0p5s": ex_shape[1],
           "ours_mean_height_0p5s": shape[0], "ours_spread_0p5s": shape[1]}
    print(f"frames in turn with Taichi's example ({ex.substeps} substeps, n = {ex.n}): ours "
          f"{mine:.2f} ms, the example {theirs:.2f} ms (medians of {frames}) -> ours is "
          f"{res['speedup']:.2f}x its speed (median of the per-frame ratios "
          f"{res['speedup_paired_median']:.2f}x)", file=out)
    print(f"after 0.5 s: mean height {shape[0]:.4f} m (example {ex_shape[0]:.4f}), "
          f"spread {shape[1]:.4f} m (example {ex_shape[1]:.4f})", file=out)
    return res
