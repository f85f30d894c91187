"""What tearing costs, measured in one process (python -m bench.tearing):
1. a frame with tearing off against tearing on with nothing tearing (hanging, n = 64);
2. the frames of the tear scene's scripted rip: the slowest ones, with how many breaks.

python -m bench.tearing --rip 128 [--step] [--set KEY=VALUE ...]: the tear scene at n x n
(substeps raised as --set n does, for symplectic Euler; --set integrator=xpbd substeps=20 runs
XPBD's small steps), its scripted rip on the fast path (the SIMD lanes) and, with --step, on
the step-by-step path: the median and slowest simulation time of the rip's frames (t = 0.3 to
1.8 s, kernels warm), the torn length (breaks x spacing) at its end, and the largest strain
beyond 5 grid spacings of held or torn particles over the rip (far_strain: the issue's "must
not buy speed by going soft": at most 0.11)."""
import dataclasses
import gc
import statistics
import time

import numpy as np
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
    print(f"tear scene {sc.n}x{sc.n}, {sc.substeps} substeps: frames without a break {quiet:.2f} ms "
          f"(median); slowest frames: " + ", ".join(f"frame {f}: {ms:.1f} ms with {k} breaks"
                                                   for ms, k, f in worst))
    print(f"most breaks in one frame: {max(k for _, k, _ in rows)} (cap {sc.tear_max_per_step} "
          f"a substep); total {c.tearing.breaks} breaks, {c.live_particles[None]} particles")


RIP = (0.3, 1.8)        # the tear scene's drag: grab at 0.3 s, let go at 1.8 s


FAR = 5                 # grid spacings: the tear-at-scale issue's "beyond 5 spacings of held or torn"


def far_strain(c):
    """The largest strain of a live structural or shear spring whose two ends lie more than FAR
    grid spacings (rest positions) from every held or torn particle: the strain Provot's limit
    must hold (0.1) where neither the hand nor a tear excuses it. Torn: the grid particles at
    the ends of any spring of the cloth as built that was cut or re-pointed; split copies are
    torn too (they sit on their parents)."""
    P0, n, orig = c.particle_count, c.scene.n, c.model.top.springs
    a, b, L, fam, alive = c.springs()
    x = c.positions().astype(np.float64)
    S0 = len(orig)
    changed = (~alive[:S0]) | (a[:S0] != orig[:, 0]) | (b[:S0] != orig[:, 1])
    special = np.zeros(P0, bool)
    special[orig[changed].ravel()] = True
    special[[p for p in c.held_ids if p < P0]] = True
    grid = special.reshape(n, n)
    near = np.zeros_like(grid)
    for di in range(-FAR, FAR + 1):                # a disc of radius FAR: the cells within it
        for dj in range(-FAR, FAR + 1):
            if di * di + dj * dj <= FAR * FAR:
                src = grid[max(0, -di): n - max(0, di), max(0, -dj): n - max(0, dj)]
                near[max(0, di): n - max(0, -di), max(0, dj): n - max(0, -dj)] |= src
    near = np.concatenate([near.ravel(), np.ones(len(x) - P0, bool)])
    keep = alive & (fam != 2) & ~near[a] & ~near[b]
    if not keep.any():
        return 0.0
    return float((np.linalg.norm(x[a[keep]] - x[b[keep]], axis=1) / L[keep] - 1.0).max())


def rip(n, lanes=True, overrides=()):
    """The tear scene's rip at n x n (and any --set overrides): (frame times over RIP in ms,
    breaks, torn length m, path, substeps, the largest far_strain of the rip's frames).
    Two runs of the same rip (bit-identical: tests/test_determinism.py): one timed, one that
    reads the strains between frames (their numpy work between timed frames slowed the frames
    after it: at 128 x 128 the median by 4-7 ms and the slowest frames by 20-50 ms)."""
    from cloth.stability import fit_substeps
    pairs = [f"n={n}", *overrides]
    sc, note = fit_substeps(scenes.load("tear").with_overrides(pairs),
                            [p.split("=", 1)[0] for p in pairs])
    gc.collect()
    c = Cloth(sc, lanes=lanes)
    out = []
    for timed in (True, False):
        if not timed:
            c.reset()
        script = DragScript(c, sc.drags)
        times, far = [], 0.0
        while c.time < RIP[1] + 1.5 * sc.frame_time:
            script.before_frame()
            t0 = time.perf_counter()
            c.step()
            ti.sync()
            if RIP[0] <= c.time <= RIP[1] + 1e-9:
                if timed:
                    times.append(1e3 * (time.perf_counter() - t0))
                else:
                    far = max(far, far_strain(c))
        breaks = c.tearing.breaks if c.tearing is not None else 0     # tear_strain=0: cannot tear
        out.append((times, breaks, far))
    (times, breaks, _), (_, again, far) = out
    assert again == breaks, f"the rip's rerun tore {again} springs, the timed run {breaks}"
    spacing = sc.size / (n - 1)
    result = times, breaks, breaks * spacing, c.path(), sc.substeps, far
    c.close()
    return result


def rip_table(n, step, overrides=()):
    for lanes in ((True, False) if step else (True,)):
        times, breaks, length, path, substeps, far = rip(n, lanes, overrides)
        what = " ".join(overrides)
        print(f"tear {n}x{n}{' ' + what if what else ''}, {substeps} substeps, {path}: rip frames (t = {RIP[0]}-{RIP[1]} s, "
              f"{len(times)}) median {statistics.median(times):.1f} ms, slowest "
              f"{max(times):.1f} ms; {breaks} breaks, torn length {length:.2f} m; max strain "
              f"beyond {FAR} spacings of held or torn particles {far:.3f}", flush=True)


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
