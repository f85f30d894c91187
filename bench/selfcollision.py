"""What self-collision costs (python -m bench.selfcollision [--sizes 32,64] [--frames 30]): the
fold scene at n x n (substeps raised as --set n raises them) as it collapses, timed a frame of
each cloth in turn (common.interleaved): with self-collision and without it, on the SIMD lanes
(the fast path) and on the step-by-step path; ns per particle-substep, the pass's cost and its
share of a substep without it on each path, and how often the neighbour lists were rebuilt
(substeps a rebuild, over the timed frames)."""
import dataclasses

import scenes
from cloth import Cloth
from cloth.stability import fit_substeps

from .common import interleaved


def cloths(n):
    sc, _ = fit_substeps(scenes.load("fold").with_overrides([f"n={n}"]), ["n"])
    off = dataclasses.replace(sc, self_collision=0).validate()
    return sc, {"self-collision, lanes": Cloth(sc),
                "without, lanes": Cloth(off),
                "self-collision, step by step": Cloth(sc, lanes=False),
                "without, step by step": Cloth(off, lanes=False)}


def table(n, frames):
    sc, cs = cloths(n)
    for c in cs.values():           # the sheet standing: compile, then let it start to fall
        for _ in range(3):
            c.step()
    s = cs["self-collision, lanes"].physics.selfc
    b0 = s.builds[None]
    ms = interleaved(cs, frames)
    builds = s.builds[None] - b0
    per = 1e6 / (n * n * sc.substeps)
    print(f"fold {n}x{n}, {sc.substeps} substeps, frames 4-{4 + frames} (medians):")
    for k, v in ms.items():
        print(f"  {k:30s} {v:8.2f} ms a frame, {v * per:6.1f} ns per particle-substep")
    for path in ("lanes", "step by step"):
        on, off = ms[f"self-collision, {path}"], ms[f"without, {path}"]
        print(f"  the pass, {path}: {(on - off) * per:.1f} ns per particle-substep, "
              f"{(on - off) / off:.0%} of a substep without it")
    print(f"  lists rebuilt every {(frames + 1) * sc.substeps / max(builds, 1):.1f} substeps "
          f"on the lanes ({builds} rebuilds), {s.dropped[None]} pairs left out", flush=True)
    for c in cs.values():
        c.close()


def cli(argv):
    from .common import Parser
    ap = Parser(prog="python -m bench.selfcollision", description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="32,64", help="grid sizes, comma-separated (default 32,64)")
    ap.add_argument("--frames", type=int, default=30, help="timed frames each (default 30)")
    a = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in a.sizes.split(",")]
    except ValueError:
        ap.error(f"--sizes {a.sizes}: expected sizes like 32,64")
    if any(n < 4 for n in sizes) or a.frames < 1:
        ap.error("--sizes at least 4 and --frames at least 1")
    for n in sizes:
        table(n, a.frames)


if __name__ == "__main__":
    import sys
    from .common import run_tool
    run_tool(lambda: cli(sys.argv[1:]))
