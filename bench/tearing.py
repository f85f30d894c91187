"""What tearing costs, measured in one process (python -m bench.tearing):
1. a frame with tearing off against tearing on with nothing tearing (hanging, n = 64);
2. the frames of the tear scene's scripted rip: the slowest ones, with how many breaks.

python -m bench.tearing --rip 128 [--step] [--set KEY=VALUE ...]: the tear scene at n x n
(substeps raised as --set n does, for symplectic Euler; --set integrator=xpbd substeps=20 runs
XPBD's small steps), its scripted rip on the fast path (the SIMD lanes) and, with --step, on
the step-by-step path: the median and slowest simulation time of the rip's frames (t = 0.3 to
1.8 s, kernels warm), and the torn length (breaks x spacing) at its end."""
import dataclasses
import gc
import statistics
import time

import taichi as ti

import scenes
from cloth import Cloth
from cloth.script import DragScript

from .common import time_frames
from .scaling import feature_scene


def main(frames=40, rounds=3):
    base = feature_scene()
    off, on = base, dataclasses.replace(base, tear_strain=5.0).validate()   # 500 %: never tears
    med = {"off": [], "on": []}
    for _ in range(rounds):            # interleaved, so drift on a shared machine hits both
        for name, sc in (("off", off), ("on", on)):
            med[name].append(statistics.median(time_frames(Cloth(sc), frames)))
    a, b = statistics.median(med["off"]), statistics.median(med["on"])
    print(f"hanging 64x64, {base.substeps} substeps: tearing off {a:.2f} ms/frame, on but "
          f"nothing tearing {b:.2f} ms/frame: x{b / a:.3f} (medians of {rounds} x {frames} frames)")

    gc.collect()                       # the hanging cloths' fields now, not in a timed frame
    sc = scenes.load("tear")
    c = Cloth(sc)
    script = DragScript(c, sc.drags)
    rows = []
    for _ in range(130):
        script.before_frame()
        before = c.tearing.breaks
        t0 = time.perf_counter()
        c.step()
        ti.sync()
        rows.append((1e3 * (time.perf_counter() - t0), c.tearing.breaks - before, c.frame))
    rows = rows[3:]                    # the first frames compile the kernels
    quiet = statistics.median(ms for ms, k, _ in rows if k == 0)
    worst = sorted(rows, reverse=True)[:3]
    print(f"tear scene 32x32, {sc.substeps} substeps: frames without a break {quiet:.2f} ms "
          f"(median); slowest frames: " + ", ".join(f"frame {f}: {ms:.1f} ms with {k} breaks"
                                                   for ms, k, f in worst))
    print(f"most breaks in one frame: {max(k for _, k, _ in rows)} (cap {sc.tear_max_per_step} "
          f"a substep); total {c.tearing.breaks} breaks, {c.live_particles[None]} particles")


RIP = (0.3, 1.8)        # the tear scene's drag: grab at 0.3 s, let go at 1.8 s


def rip(n, lanes=True, overrides=()):
    """The tear scene's rip at n x n (and any --set overrides): (frame times over RIP in ms,
    breaks, torn length m, path, substeps)."""
    from cloth.stability import fit_substeps
    pairs = [f"n={n}", *overrides]
    sc, note = fit_substeps(scenes.load("tear").with_overrides(pairs),
                            [p.split("=", 1)[0] for p in pairs])
    gc.collect()
    c = Cloth(sc, lanes=lanes)
    script = DragScript(c, sc.drags)
    times = []
    while c.time < RIP[1] + 1.5 * sc.frame_time:
        script.before_frame()
        t0 = time.perf_counter()
        c.step()
        ti.sync()
        if RIP[0] <= c.time <= RIP[1] + 1e-9:
            times.append(1e3 * (time.perf_counter() - t0))
    spacing = sc.size / (n - 1)
    breaks = c.tearing.breaks if c.tearing is not None else 0     # tear_strain=0: cannot tear
    out = times, breaks, breaks * spacing, c.path(), sc.substeps
    c.close()
    return out


def rip_table(n, step, overrides=()):
    for lanes in ((True, False) if step else (True,)):
        times, breaks, length, path, substeps = rip(n, lanes, overrides)
        what = " ".join(overrides)
        print(f"tear {n}x{n}{' ' + what if what else ''}, {substeps} substeps, {path}: rip frames (t = {RIP[0]}-{RIP[1]} s, "
              f"{len(times)}) median {statistics.median(times):.1f} ms, slowest "
              f"{max(times):.1f} ms; {breaks} breaks, torn length {length:.2f} m", flush=True)


def cli(argv):
    from .common import Parser
    ap = Parser(prog="python -m bench.tearing", description=__doc__.splitlines()[0])
    ap.add_argument("--rip", type=int, metavar="N", help="the tear scene's rip at N x N only")
    ap.add_argument("--step", action="store_true", help="with --rip: the step-by-step path too")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="with --rip: scene overrides, as main.py's --set (integrator=xpbd ...)")
    a = ap.parse_args(argv)
    if a.set and not a.rip:
        ap.error("--set goes with --rip")
    if a.rip:
        rip_table(a.rip, a.step, a.set)
    else:
        main()


if __name__ == "__main__":
    import sys
    from .common import run_tool
    run_tool(lambda: cli(sys.argv[1:]))
