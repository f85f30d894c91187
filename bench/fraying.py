"""What fraying costs (python -m bench.fraying [--frames 110] [--scene fray]): the fray scene's
scripted rip with its torn edges fraying into yarns (tear_model=fray) against the same rip by
vertex splitting (tear_model=split), both on the fast tearable path (the SIMD lanes), a frame of
each in turn; then the yarns' tubes (ui/yarns.py) built for the frayed cloth, frame by frame
(the mesh rebuilt where the topology changed, the vertices every frame)."""
import dataclasses
import statistics
import time

import numpy as np
import taichi as ti

import scenes
from cloth import Cloth
from cloth.script import DragScript


def run(name, frames):
    fray = scenes.load(name)
    split = dataclasses.replace(fray, tear_model="split").validate()
    cs = {"fray": Cloth(fray), "split": Cloth(split)}
    scripts = {k: DragScript(c, c.scene.drags) for k, c in cs.items()}
    times = {k: [] for k in cs}
    rows = {k: [] for k in cs}
    for f in range(frames):
        for k, c in cs.items():
            scripts[k].before_frame()
            t0 = time.perf_counter()
            c.step()
            ti.sync()
            times[k].append(1e3 * (time.perf_counter() - t0))
            rows[k].append(c.tearing.breaks)
    # frames 0-1 compile; the rip: from the first tear of either to the end
    first = min(next((i for i, b in enumerate(r) if b), frames) for r in rows.values())
    print(f"{name} {fray.n}x{fray.n}, {fray.substeps} substeps, {cs['fray'].path()}, "
          f"frames 2-{frames - 1} (first tear at frame {first}):")
    med = {}
    for k in cs:
        t = np.array(times[k])
        med[k] = statistics.median(t[max(first, 2):]) if first < frames - 1 else float("nan")
        print(f"  {k:6s} {statistics.median(t[2:]):7.2f} ms a frame (median), during the rip "
              f"{med[k]:7.2f} ms, slowest {t[2:].max():7.2f} ms; torn {cs[k].tearing.breaks}")
    st = cs["fray"].stats()
    print(f"  fray / split during the rip: {med['fray'] / med['split']:.2f}x; frayed "
          f"{st['frayed']} crossings, {st['yarn_free_length']:.3f} m of thread free", flush=True)
    return cs["fray"]


def yarn_times(name, frames):
    """The yarn tubes of a replayed fray run, per frame: (build ms, vertices ms) medians."""
    from ui import render
    c = Cloth(scenes.load(name))
    script = DragScript(c, c.scene.drags)
    fr = render.Frame(c)
    build, total, verts = [], [], []
    for f in range(frames):
        script.before_frame()
        c.step()
        changed = (c.topology_version, bool(c.params.draw_yarns)) != fr.yarns.key
        t0 = time.perf_counter()
        fr.yarns.update(fr)
        dt = 1e3 * (time.perf_counter() - t0)
        total.append(dt)
        if changed:
            build.append(dt)
        verts.append(fr.yarns.vertices)
    print(f"  yarn tubes: {statistics.median(total):.2f} ms a frame (median), "
          f"{max(total):.2f} ms slowest, {statistics.median(build) if build else 0:.2f} ms "
          f"in the {len(build)} frames whose topology changed; {max(verts)} vertices at most",
          flush=True)


def cli(argv):
    from .common import Parser
    ap = Parser(prog="python -m bench.fraying", description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=110, help="frames of the rip (default 110)")
    ap.add_argument("--scene", default="fray", help="a scene whose hand tears (default fray)")
    a = ap.parse_args(argv)
    if a.frames < 4:
        ap.error("--frames at least 4")
    try:
        scenes.load(a.scene)
    except Exception as e:       # noqa: BLE001 - SceneError: one line
        ap.error(str(e))
    run(a.scene, a.frames)
    yarn_times(a.scene, a.frames)


if __name__ == "__main__":
    import sys
    from .common import run_tool
    run_tool(lambda: cli(sys.argv[1:]))
