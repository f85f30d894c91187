"""The floor of the app's render time: a minimal GGUI program with none of this project's code,
drawing what the app draws in its window (a moving n x n two-sided mesh with per-vertex colours,
ambient and one point light, a small panel with a text and a slider) and timing each frame:

    python -m bench.ggui_floor [--n 72] [--copies 1] [--width 1024] [--height 768] [--frames 120]
                               [--offscreen] [--patched]

In a window (a display, or Xvfb: bench.window starts one) a frame is the mesh's upload, the
draw and show(); --offscreen reads the picture back instead of showing it, as the headless
recorder does; --copies K draws K such meshes side by side in one (as --compare does). It prints
the median ms a frame after 20 frames of warm-up, as JSON with --json.

The floor is Taichi's GGUI as installed: its stock shaders and a point light. --patched draws
instead as this project's renderers do (its shaders from ui/ggui_fix.py, the light at the
vertices, a white ambient and no point light): what GGUI costs for the mesh alone once the
per-pixel light is gone, the floor of the app as it now draws.
"""
import argparse
import json
import statistics
import sys
import time

import taichi as ti

WARMUP = 20


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m bench.ggui_floor", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=72, help="mesh vertices a side (default 72, the tear scene)")
    ap.add_argument("--copies", type=int, default=1, help="meshes side by side (default 1)")
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=768)
    ap.add_argument("--frames", type=int, default=120, help="frames timed (default 120)")
    ap.add_argument("--offscreen", action="store_true", help="read the picture back, no window")
    ap.add_argument("--patched", action="store_true",
                    help="this project's shaders and vertex lighting (ui/ggui_fix.py) instead of stock GGUI")
    ap.add_argument("--json", help="write {'ms_per_frame': ..} to this file")
    a = ap.parse_args(argv)
    if not (2 <= a.n <= 1024 and 1 <= a.copies <= 8 and a.frames >= 1
            and 16 <= a.width <= 8192 and 16 <= a.height <= 8192):
        ap.error("--n 2..1024, --copies 1..8, --frames at least 1, --width and --height 16..8192")
    ti.init(arch=ti.cpu, offline_cache=True, log_level=ti.WARN)
    if a.patched:
        import ui.ggui_fix  # noqa: F401  (replaces ti.ui.Window)
    n, m = a.n, a.copies
    pos = ti.Vector.field(3, ti.f32, m * n * n)
    nrm = ti.Vector.field(3, ti.f32, m * n * n)
    col = ti.Vector.field(3, ti.f32, m * n * n)
    idx = ti.field(ti.i32, m * 6 * (n - 1) * (n - 1))
    lit = ti.Vector.field(3, ti.f32, m * n * n)

    @ti.kernel
    def build():
        for c, i, j in ti.ndrange(m, n - 1, n - 1):
            k, q = 6 * ((c * (n - 1) + i) * (n - 1) + j), (c * n + i) * n + j
            idx[k + 0], idx[k + 1], idx[k + 2] = q, q + n, q + 1
            idx[k + 3], idx[k + 4], idx[k + 5] = q + 1, q + n, q + n + 1
        for c, i, j in ti.ndrange(m, n, n):
            col[(c * n + i) * n + j] = ti.Vector([0.8, 0.3 + 0.4 * ((i // 4 + j // 4) % 2), 0.3])

    @ti.kernel
    def move(t: ti.f32):
        for c, i, j in ti.ndrange(m, n, n):
            u, v = i / (n - 1), j / (n - 1)
            h = 0.08 * ti.sin(6.0 * u + 2.0 * t) * ti.cos(4.0 * v + t)
            pos[(c * n + i) * n + j] = ti.Vector([u - 0.5 + 1.2 * (c - 0.5 * (m - 1)), 1.2 - v, h])
            nrm[(c * n + i) * n + j] = ti.Vector([-0.48 * ti.cos(6.0 * u + 2.0 * t) * ti.cos(4.0 * v + t),
                                                  0.0, 1.0]).normalized()

    @ti.kernel
    def light(at: ti.types.vector(3, ti.f32)):      # --patched: at the vertices, as the app
        for k in pos:
            lit[k] = col[k] * (0.45 + 0.7 * ti.abs(nrm[k].dot((at - pos[k]).normalized())))

    build()
    window = ti.ui.Window("GGUI floor", (a.width, a.height), vsync=False, show_window=not a.offscreen)
    canvas, scene = window.get_canvas(), window.get_scene()
    camera = ti.ui.Camera()
    camera.position(0.0, 0.9, 2.2 * max(1.0, 0.6 * m))    # back off until the copies fit
    camera.lookat(0.0, 0.8, 0.0)
    camera.fov(45)
    slider, times = 0.5, []
    for k in range(WARMUP + a.frames):
        t0 = time.perf_counter()
        move(0.05 * k)
        canvas.set_background_color((0.93, 0.94, 0.96))
        scene.set_camera(camera)
        if a.patched:
            light(ti.Vector([1.5, 3.8, 2.5]))
            scene.ambient_light((1.0, 1.0, 1.0))
            scene.mesh(pos, indices=idx, normals=nrm, per_vertex_color=lit, two_sided=True)
        else:
            scene.ambient_light((0.45,) * 3)
            scene.point_light((1.5, 3.8, 2.5), (0.7,) * 3)
            scene.mesh(pos, indices=idx, normals=nrm, per_vertex_color=col, two_sided=True)
        canvas.scene(scene)
        gui = window.get_gui()
        with gui.sub_window("floor", 0.01, 0.01, 0.25, 0.12):
            gui.text(f"frame {k}")
            slider = gui.slider_float("value", slider, 0.0, 1.0)
        if a.offscreen:
            window.get_image_buffer_as_numpy()
        else:
            window.show()
        if k >= WARMUP:
            times.append(1e3 * (time.perf_counter() - t0))
    ms = statistics.median(times)
    where = ("offscreen" if a.offscreen else "window") + (", patched" if a.patched else "")
    mesh = f"{m} x " * (m > 1) + f"{n} x {n} mesh"
    print(f"ggui floor ({where}, {mesh}, {a.width} x {a.height}): {ms:.1f} ms a frame "
          f"(median of {a.frames})")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"ms_per_frame": ms, "n": n, "copies": m, "where": where, "patched": a.patched,
                       "frames": a.frames}, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
