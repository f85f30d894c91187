"""NVIDIA Warp's CPU cloth benchmark, set up here (python -m bench.warp [--n N] [--frames F]).

Warp ships a cloth benchmark (warp/examples/benchmarks/benchmark_cloth.py in its repository,
not in its wheel): an N x N grid of spacing 0.1 m lying flat, two corners of one edge fixed, 0.1 kg a
particle, structural, shear and bend springs (one and two cells apart) of k = 1000 N/m and a
damper of 10 N s/m each, gravity 9.81 m/s^2, no drag, semi-implicit Euler at 16 substeps of a
60 Hz frame, one second of frames; at N = 128 that is 16,384 particles and 97,026 springs.

The same cloth here is a scene on the rope rule (k = ks / L, so ks = 1000 L per family) and
symplectic Euler, timed three ways, interleaved frame by frame so that drift on this shared
machine hits all alike:
  untearable      the benchmark as Warp runs it (no strain limit, nothing can tear);
  Provot          the same with Provot's limit on (10 %, 4 sweeps), as the tear scene;
  tearable        Provot's limit and tearing on (tear_strain 0.3, as the tear scene).
With --warp, and warp-lang installed (pip install warp-lang; not a requirement of the project),
Warp's own two kernels for this cloth (spring forces with atomic adds, then the integration)
are timed on the CPU in the same process: a port of its benchmark's setup, not its files.
"""
import dataclasses

import numpy as np

from cloth import Cloth, Scene

from .common import interleaved

SPACING, K, KD, MASS, SUBSTEPS, FPS = 0.1, 1000.0, 10.0, 0.1, 16, 60


def warp_scene(n, **changes):
    """Warp's benchmark cloth as a scene: the grid in the x-z plane, (0, 0) and (1, 0) pinned."""
    sc = Scene(
        name="warp", summary="NVIDIA Warp's cloth benchmark",
        n=n, size=SPACING * (n - 1), mass=MASS * n * n,
        spring_scaling="rope", ks=K * SPACING, ks_shear=K * SPACING * np.sqrt(2.0),
        ks_bend=K * 2 * SPACING, kd=KD, drag=0.0, gravity=9.81,
        integrator="symplectic_euler", dt=1.0 / FPS / SUBSTEPS, substeps=SUBSTEPS,
        strain_limit=0.0, tear_strain=0.0,
        origin=(0.0, 0.0, 0.0), axis_u=(1.0, 0.0, 0.0), axis_v=(0.0, 0.0, 1.0),
        pins=((0.0, 0.0), (1.0, 0.0)),
        camera=((0.5 * SPACING * n, 2.0, 2.5 * SPACING * n), (0.5 * SPACING * n, -2.0, 0.0)),
    )
    return dataclasses.replace(sc, **changes).validate()


VARIANTS = {
    "untearable": {},
    "Provot": {"strain_limit": 0.1, "strain_iters": 4},
    "tearable": {"strain_limit": 0.1, "strain_iters": 4, "tear_strain": 0.3, "tear_max_per_step": 4},
}


def run(n, frames, with_warp):
    """Median ms a frame of each variant (and of Warp's, with_warp and warp-lang installed)
    over `frames` frames, interleaved; with the springs' count, each cloth's path and max
    strain at the end, and what the tearable cloth tore."""
    cloths = {k: Cloth(warp_scene(n, **v)) for k, v in VARIANTS.items()}
    warp = None
    if with_warp:
        try:
            import warp as wp
        except ImportError:
            wp = None
        if wp is not None:
            from .warp_kernels import WarpCloth
            warp = cloths["Warp"] = WarpCloth(wp, n, SPACING, K, KD, MASS, SUBSTEPS, FPS)
    ms = interleaved(cloths, frames)
    ours = {k: c for k, c in cloths.items() if k in VARIANTS}
    tearable = ours["tearable"]
    info = {"springs": int(ours["untearable"].model.live_springs[None]),
            "breaks": tearable.tearing.breaks if tearable.tearing is not None else 0,
            "paths": {k: c.path() for k, c in ours.items()},
            "strain": {k: float(c.stats()["max_strain"]) for k, c in ours.items()},
            "warp": None if warp is None else (wp.__version__, warp.springs)}
    for c in ours.values():
        c.close()
    return ms, info


def cli(argv):
    from .common import Parser
    ap = Parser(prog="python -m bench.warp", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=128, help="grid size (Warp's benchmark: 32, 64, 128)")
    ap.add_argument("--frames", type=int, default=60, help="timed frames (Warp's: 60, one second)")
    ap.add_argument("--warp", action="store_true", help="also time Warp's kernels (needs warp-lang)")
    a = ap.parse_args(argv)
    if a.n < 4 or a.frames < 1:
        ap.error("--n must be at least 4 and --frames at least 1")
    ms, info = run(a.n, a.frames, a.warp)
    print(f"Warp's cloth benchmark at {a.n} x {a.n}: {a.n * a.n} particles, {info['springs']} springs, "
          f"{SUBSTEPS} substeps, median of {a.frames} frames (interleaved, a frame of each in turn)")
    print("| cloth | path | ms per frame | max strain at the end |" + (" Warp's time over this |" if "Warp" in ms else ""))
    print("| --- | --- | --- | --- |" + (" --- |" if "Warp" in ms else ""))
    for k in VARIANTS:
        ratio = f" {ms['Warp'] / ms[k]:.2f}x |" if "Warp" in ms else ""
        print(f"| {k} | {info['paths'][k]} | {ms[k]:.2f} | {info['strain'][k]:.3f} |{ratio}")
    if "Warp" in ms:
        version, springs = info["warp"]
        print(f"| Warp {version}, its CPU device ({springs} springs) | spring pass with atomics, then "
              f"integration, a launch each a substep | {ms['Warp']:.2f} | |")
    elif a.warp:
        print("warp-lang is not installed (pip install warp-lang): Warp not timed")
    print(f"the tearable cloth tore {info['breaks']} springs")


if __name__ == "__main__":
    import sys
    from .common import run_tool
    run_tool(lambda: cli(sys.argv[1:]))
