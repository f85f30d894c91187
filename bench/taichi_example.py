"""Taichi's own GGUI cloth example (shipped in the taichi wheel), run as it is: its module is
imported from the installed wheel and its own `substep` kernel is called, unmodified, on the
CPU backend. `load()` puts it in the running Taichi program, so `python main.py --bench --scene
drape --compare-example` can time it frame by frame alternating with ours (both see the same
machine load). Run alone, this script times only the example and prints one JSON line:

    python -m bench.taichi_example [--frames N]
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

PATH = os.path.join(os.path.dirname(ti.__file__), "examples", "ggui_examples",
                    "mass_spring_3d_ggui.py")


# The example's own start draws a random offset of its cloth (ti.random, +-5 cm) from a state
# that depends on what the process ran before, and over that range its answer after 0.5 s parts
# from ours by up to 16 mm: the first draw of a fresh program (seed 0), pinned.
OFFSET = (-0.04097438, 0.02161017)


class Example:
    """The example's module, its fields in the running Taichi program."""

    def __init__(self, initialised):
        real_init = ti.init
        # The example calls ti.init(arch=ti.vulkan or cuda) at import: keep the program that is
        # running (ours, on the CPU), or start one on the CPU.
        ti.init = (lambda *a, **k: None) if initialised else (
            lambda *a, **k: real_init(arch=ti.cpu, log_level=ti.WARN))
        try:
            spec = importlib.util.spec_from_file_location("taichi_cloth_example", PATH)
            self.mod = importlib.util.module_from_spec(spec)
            with contextlib.redirect_stdout(io.StringIO()):
                spec.loader.exec_module(self.mod)
        finally:
            ti.init = real_init
        self.substeps, self.n, self.dt = self.mod.substeps, self.mod.n, self.mod.dt

    def reset(self):
        """The example's start: a flat cloth (its own initialize kernel) moved to the pinned
        OFFSET instead of its random one; later resets return to the same start."""
        if not hasattr(self, "start"):
            self.mod.initialize_mass_points()
            x = self.mod.x.to_numpy()
            # its particle (i, j) at (i q - 0.5 + offset_x, 0.6, j q - 0.5 + offset_z), the
            # same bits whatever it drew
            q = np.arange(self.n) * float(self.mod.quad_size) - 0.5
            x[..., 0] = (q[:, None] + OFFSET[0]).astype(x.dtype)
            x[..., 2] = (q[None, :] + OFFSET[1]).astype(x.dtype)
            self.start = x
        self.mod.x.from_numpy(self.start)
        self.mod.v.fill(0)

    def origin(self):
        """Where its particle (0, 0) starts (m): ours starts there too, to compare answers."""
        self.reset()
        return tuple(float(c) for c in self.start[0, 0])

    def frame(self):
        for _ in range(self.substeps):
            self.mod.substep()

    def shape_after(self, seconds):
        """Mean height and spread (RMS distance from the centroid) after `seconds`."""
        self.reset()
        t = 0.0
        while t < seconds - 1e-9:
            self.frame()
            t += self.substeps * self.dt
        x = self.mod.x.to_numpy().reshape(-1, 3).astype(np.float64)
        return float(x[:, 1].mean()), float(np.sqrt(((x - x.mean(0)) ** 2).sum(1).mean()))


def load():
    """The example in the Taichi program that is running (the caller started it on the CPU)."""
    return Example(initialised=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=60)
    a = ap.parse_args()
    ex = Example(initialised=False)
    mean_y, spread = ex.shape_after(0.5)
    ex.reset()
    times = []
    for k in range(3 + a.frames):
        t0 = time.perf_counter()
        ex.frame()
        ti.sync()
        if k >= 3:
            times.append(1e3 * (time.perf_counter() - t0))
    print(json.dumps({"ms_per_frame": statistics.median(times), "substeps": ex.substeps,
                      "n": ex.n, "frames": a.frames, "mean_height_0p5s": mean_y,
                      "spread_0p5s": spread}))


if __name__ == "__main__":
    main()
