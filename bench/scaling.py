"""Cost against cloth size, a tearable cloth's cost and what each feature costs
(python main.py --bench --scaling [--json FILE]), all measured interleaved in one run."""
import dataclasses
import json
import sys

import scenes
from cloth import Cloth, Sphere, stability

from .common import interleaved, machine


SCALING_SIZES = (32, 64, 128, 256, 512)        # on the CPU
GPU_SIZES = (128, 256, 512, 1024)               # 1024^2: a million particles
TEAR_SIZES = (32, 64, 128, 256, 512)     # 512^2 takes seconds a frame: its ~620 substeps
GPU_TEAR_SIZES = (256, 512, 1024)


def tearable_at(n):
    """The tear scene's cloth at n x n without its scripted hand, substeps at 0.8 of the
    predicted stability limit (finer cloths need smaller steps)."""
    from scenes.tear import SMALL          # the 40 substeps the table was measured from
    sc = dataclasses.replace(scenes.load("tear").with_overrides(SMALL), name=f"tear{n}", n=n,
                             drags=()).validate()
    return sc.with_overrides([f"substeps={max(sc.substeps, stability.stable_substeps(sc))}"])


def example_at(n):
    """Taichi's example configuration (the drape scene) at n x n: one kilogram a particle,
    Y = 3e4, damping 1e4 / n, 53 substeps; dt = 4e-2 / 512 keeps every size stable."""
    base = scenes.load("drape")
    return dataclasses.replace(base, name=f"drape{n}", n=n, size=(n - 1) / n, mass=float(n * n),
                               kd=1e4 / n, dt=4e-2 / 512).validate()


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
    python -m bench.tearing measure."""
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
