"""What tearing costs, measured in one process (python -m bench.tearing):
1. a frame with tearing off against tearing on with nothing tearing (hanging, n = 64);
2. the frames of the tear scene's scripted rip: the slowest ones, with how many breaks."""
import dataclasses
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


if __name__ == "__main__":
    from .common import run_tool
    run_tool(main)
