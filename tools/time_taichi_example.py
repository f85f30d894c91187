"""Time Taichi's own GGUI cloth example (shipped in the taichi wheel) the way
`python main.py --bench --scene drape` times ours: its own substep kernel, unmodified, on the
CPU backend, median ms per frame after a warm-up. Prints one JSON line.

    python tools/time_taichi_example.py [--frames N]
"""
import argparse
import contextlib
import importlib.util
import io
import json
import os
import statistics
import time

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
import numpy as np  # noqa: E402
import taichi as ti  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=60)
    a = ap.parse_args()
    real_init = ti.init
    # The example picks Vulkan or CUDA at import; run it on the CPU, as ours runs here.
    ti.init = lambda *args, **kw: real_init(arch=ti.cpu, log_level=ti.WARN)
    path = os.path.join(os.path.dirname(ti.__file__), "examples", "ggui_examples",
                        "mass_spring_3d_ggui.py")
    spec = importlib.util.spec_from_file_location("taichi_cloth_example", path)
    ex = importlib.util.module_from_spec(spec)
    with contextlib.redirect_stdout(io.StringIO()):
        spec.loader.exec_module(ex)
    ti.init = real_init

    def frame():
        for _ in range(ex.substeps):
            ex.substep()

    ex.initialize_mass_points()
    t = 0.0
    while t < 0.5 - 1e-9:            # the answer after 0.5 s, as ours reports it
        frame()
        t += ex.substeps * ex.dt
    x = ex.x.to_numpy().reshape(-1, 3).astype(np.float64)
    mean_y = float(x[:, 1].mean())
    spread = float(np.sqrt(((x - x.mean(0)) ** 2).sum(1).mean()))
    ex.initialize_mass_points()
    times = []
    for k in range(3 + a.frames):
        t0 = time.perf_counter()
        frame()
        ti.sync()
        if k >= 3:
            times.append(1e3 * (time.perf_counter() - t0))
    print(json.dumps({"ms_per_frame": statistics.median(times), "substeps": ex.substeps,
                      "n": ex.n, "frames": a.frames, "mean_height_0p5s": mean_y,
                      "spread_0p5s": spread}))


if __name__ == "__main__":
    main()
