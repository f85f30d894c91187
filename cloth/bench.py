"""Benchmarks. `bench_scene` times one scene's simulation alone (no rendering): a warm-up
that compiles every kernel, then the median over timed frames."""
import dataclasses
import importlib.util
import json
import os
import platform
import statistics
import sys
import time

import numpy as np
import taichi as ti

from . import stability
from .scene import Sphere
from .script import DragScript
from .sim import Cloth

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE_TIMER = os.path.join(ROOT, "tools", "time_taichi_example.py")


def machine():
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(),
            "taichi": ".".join(str(v) for v in ti.__version__)}


def time_frames(cloth, frames, warmup=3, profile=False):
    """Per-frame wall times (ms) of cloth.step(), synchronised, after `warmup` frames; with
    `profile` (Taichi started with kernel_profiler) the kernel profile of the timed frames."""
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


def bench_scene(sc, arch, frames=60, json_path=None, compare_example=False, seed=0,
                profile=False, out=sys.stdout):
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
    if json_path:
        with open(json_path, "w") as f:
            json.dump(row, f, indent=2)
        print(f"wrote {json_path}", file=out)
    return 0


def compare_with_example(sc, frames, seed, out):
    """Time Taichi's own cloth example (its installed kernels, run unmodified on the CPU) in this
    process, a frame of ours and a frame of the example in turn, so both see the same machine
    load; then compare the answer after 0.5 s."""
    spec = importlib.util.spec_from_file_location("time_taichi_example", EXAMPLE_TIMER)
    timer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(timer)
    try:
        ex = timer.load()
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


SCALING_SIZES = (32, 64, 128, 256, 512)        # on the CPU
GPU_SIZES = (128, 256, 512, 1024)               # 1024^2: a million particles
TEAR_SIZES = (32, 64, 128)
GPU_TEAR_SIZES = (256, 512, 1024)


def tearable_at(n):
    """The tear scene's cloth at n x n without its scripted hand, substeps at 0.8 of the
    predicted stability limit (finer cloths need smaller steps)."""
    import scenes
    sc = dataclasses.replace(scenes.load("tear"), name=f"tear{n}", n=n, drags=()).validate()
    return sc.with_overrides([f"substeps={max(sc.substeps, stability.stable_substeps(sc))}"])


def example_at(n):
    """Taichi's example configuration (the drape scene) at n x n: one kilogram a particle,
    Y = 3e4, damping 1e4 / n, 53 substeps; dt = 4e-2 / 512 keeps every size stable."""
    import scenes
    base = scenes.load("drape")
    return dataclasses.replace(base, name=f"drape{n}", n=n, size=(n - 1) / n, mass=float(n * n),
                               kd=1e4 / n, dt=4e-2 / 512).validate()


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


def bench_scaling(arch, rounds=15, json_path=None, out=sys.stdout):
    """Cost against size (time per particle-substep, memory per particle) and the cost of each
    feature, both measured interleaved in this one run."""
    res = {"arch": arch, "machine": machine(), "scaling": [], "tearable": [], "features": []}
    gpu = arch not in ("x64", "arm64")
    sizes = GPU_SIZES if gpu else SCALING_SIZES
    cloths = {n: Cloth(example_at(n)) for n in sizes}
    ms = interleaved(cloths, rounds)
    print(f"cost against size: Taichi's example configuration at n x n, 53 substeps, arch={arch} "
          f"(medians of {rounds} frames, interleaved)", file=out)
    print("| n | particles | path | ms per frame | ns per particle-substep | bytes per particle "
          "| of the minimum |", file=out)
    print("| --- | --- | --- | --- | --- | --- | --- |", file=out)
    for n, c in cloths.items():
        mem = c.memory()
        row = {"n": n, "particles": c.particle_count, "path": c.path(), "ms_per_frame": ms[n],
               "ns_per_particle_substep": 1e6 * ms[n] / (c.particle_count * c.scene.substeps),
               "bytes_per_particle": mem["total"] / c.particle_count,
               "minimum_bytes_per_particle": mem["minimum"] / c.particle_count}
        res["scaling"].append(row)
        print(f"| {n} | {row['particles']} | {row['path']} | {ms[n]:.2f} | "
              f"{row['ns_per_particle_substep']:.2f} | {row['bytes_per_particle']:.0f} | "
              f"{mem['total'] / mem['minimum']:.2f}x |", file=out)
    ns = [r["ns_per_particle_substep"] for r in res["scaling"]]
    print(f"spread of the time per particle-substep: {max(ns) / min(ns):.2f}x from "
          f"{sizes[0]}^2 to {sizes[-1]}^2", file=out)
    del cloths

    # a cloth that can tear: the tear scene's material at n x n, tearing on, nothing pulling
    cloths = {n: Cloth(tearable_at(n)) for n in (GPU_TEAR_SIZES if gpu else TEAR_SIZES)}
    ms = interleaved(cloths, max(3, rounds // 3))
    print(f"tearable cloth: the tear scene at n x n (Provot's limit, tearing on, nothing pulling; "
          f"substeps at 0.8 of the predicted limit), arch={arch}", file=out)
    print("| n | particles | substeps | ms per frame | ns per particle-substep | frames per second |",
          file=out)
    print("| --- | --- | --- | --- | --- | --- |", file=out)
    for n, c in cloths.items():
        row = {"n": n, "particles": c.particle_count, "substeps": c.scene.substeps,
               "ms_per_frame": ms[n],
               "ns_per_particle_substep": 1e6 * ms[n] / (c.particle_count * c.scene.substeps)}
        res["tearable"].append(row)
        print(f"| {n} | {c.particle_count} | {c.scene.substeps} | {ms[n]:.2f} | "
              f"{row['ns_per_particle_substep']:.2f} | {1e3 / ms[n]:.1f} |", file=out)
    del cloths

    res["features"] = feature_costs(rounds, out)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(res, f, indent=2)
        print(f"wrote {json_path}", file=out)
    return 0


def feature_scene():
    """hanging at 64 x 64, substeps at 0.8 of the predicted limit: where feature costs and
    tools/bench_tearing.py measure."""
    import scenes
    base = dataclasses.replace(scenes.load("hanging"), n=64).validate()
    return base.with_overrides([f"substeps={stability.stable_substeps(base)}"])


def feature_costs(rounds, out):
    """What each feature costs when a scene uses it, and what tearing costs when it is
    compiled in but nothing tears, on one scene (hanging 64 x 64 with Provot's limit)."""
    base = feature_scene()
    variants = {
        "springs, gravity, drag, Provot's limit": {},
        "the same without Provot's limit": {"strain_limit": 0.0},
        "+ wind": {"wind": (3.0, 0.0, 1.0)},
        "+ ground": {"ground": -1.0},
        "+ a sphere": {"spheres": (Sphere((0.0, -1.0, 0.0), 0.3),)},
        "+ tearing, nothing tearing": {"tear_strain": 5.0},    # 500 %: never reached
    }
    cloths = {k: Cloth(dataclasses.replace(base, **v).validate()) for k, v in variants.items()}
    ms = interleaved(cloths, rounds)
    first = ms["springs, gravity, drag, Provot's limit"]
    print(f"feature costs: hanging 64 x 64, {base.substeps} substeps (medians of {rounds} frames, "
          "interleaved)", file=out)
    print("| the scene uses | path | ms per frame | against the first |", file=out)
    print("| --- | --- | --- | --- |", file=out)
    rows = []
    for k, c in cloths.items():
        rows.append({"variant": k, "path": c.path(), "ms_per_frame": ms[k], "ratio": ms[k] / first})
        print(f"| {k} | {c.path()} | {ms[k]:.2f} | {ms[k] / first:.2f}x |", file=out)
    return rows
