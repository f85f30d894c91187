"""The interactive window (GGUI): grab the cloth with the left mouse button and pull it;
right button orbits, shift + right (or middle) pans, Page Up/Down or +/- zoom.
Keys: space pause, n one frame, r reset, 1-9 scene, s strain colours, w wireframe,
h hide the panel, Escape quit."""
import dataclasses
import json
import sys
import time

import numpy as np
import taichi as ti

import scenes
from cloth import Cloth
from cloth.script import DragScript
from cloth.sim import Unstable

from . import camera as cam_mod
from . import render

KEYS = [("LMB", "grab and pull"), ("RMB", "orbit"), ("shift+RMB / MMB", "pan"),
        ("+ / -", "zoom"), ("space", "pause"), ("n", "one frame"), ("r", "reset"),
        ("1-9", "scene"), ("s", "strain colours"), ("w", "wireframe"), ("h", "hide panel"),
        ("Esc", "quit")]
SLIDERS = [("ks", 0.0, 200.0), ("ks_shear", 0.0, 50.0), ("ks_bend", 0.0, 5.0), ("kd", 0.0, 0.2),
           ("drag", 0.0, 2.0), ("strain_limit", 0.0, 0.5), ("wind_coeff", 0.0, 5.0)]


class App:
    def __init__(self, scene, args):
        self.args = args
        try:
            self.window = ti.ui.Window(f"Tearcloth - {scene.name}", (args.width, args.height),
                                       vsync=True)
        except RuntimeError as e:
            raise SystemExit(f"main.py: error: cannot open a window ({e}); on a machine "
                             f"without a display use --headless --out FILE.mp4") from None
        self.stats = open(args.stats, "w") if args.stats else None
        self.load(scene)
        self.paused, self.strain, self.wire, self.panel = False, False, False, True
        self.fps, self.sim_ms, self.render_ms = 0.0, 0.0, 0.0

    def load(self, scene):
        self.scene = scene
        self.cloth = Cloth(scene, seed=self.args.seed)
        self.frame = render.Frame(self.cloth)
        self.renderer = render.GGUIRenderer(self.frame, self.args.width, self.args.height,
                                            window=self.window)
        self.camera = render.make_camera(scene)
        self.orbit = cam_mod.Orbit(*scene.camera)
        self.script = DragScript(self.cloth, ())         # the mouse drives the app
        self.grab = None
        self.mouse_prev = None

    # ---------------------------------------------------------------- input
    def aspect(self):
        w, h = self.window.get_window_shape()
        return w / max(h, 1)

    def handle_keys(self):
        w = self.window
        for e in w.get_events(ti.ui.PRESS):
            k = e.key
            if k == ti.ui.ESCAPE:
                w.running = False
            elif k == " ":
                self.paused = not self.paused
            elif k == "n":
                self.step_once = True
            elif k == "r":
                self.load(self.scene)
            elif k == "s":
                self.strain = not self.strain
            elif k == "w":
                self.wire = not self.wire
            elif k == "h":
                self.panel = not self.panel
            elif k in ("=", "+", ti.ui.UP):
                self.orbit.zoom(0.9)
            elif k in ("-", ti.ui.DOWN):
                self.orbit.zoom(1.1)
            elif isinstance(k, str) and k.isdigit() and 1 <= int(k) <= len(scenes.ORDER):
                self.load(scenes.load(scenes.ORDER[int(k) - 1]))

    def handle_mouse(self):
        w = self.window
        cur = np.array(w.get_cursor_pos(), float)
        prev = self.mouse_prev if self.mouse_prev is not None else cur
        self.mouse_prev = cur
        d = cur - prev
        if w.is_pressed(ti.ui.RMB) or w.is_pressed(ti.ui.MMB):
            if w.is_pressed(ti.ui.SHIFT) or w.is_pressed(ti.ui.MMB):
                self.orbit.pan(d[0], d[1])
            else:
                self.orbit.rotate(d[0], d[1])
        c = self.cloth
        if w.is_pressed(ti.ui.LMB):
            origin, direction = cam_mod.cursor_ray(self.camera, self.aspect(), cur)
            if self.grab is None:
                p = cam_mod.pick_particle(c.positions(), origin, direction, 1.5 * c.scene.spacing)
                if p is not None and c.grab(p, 1.5 * c.scene.spacing):
                    anchor = c.positions()[p].astype(float)
                    self.grab = {"anchor": anchor, "normal": -direction, "target": anchor,
                                 "prev": anchor}
            else:
                g = self.grab
                g["prev"], g["target"] = g["target"], cam_mod.drag_target(
                    origin, direction, g["anchor"], g["normal"])
                c.drag_to(g["target"])
        elif self.grab is not None:
            g = self.grab
            c.release(velocity=(g["target"] - g["prev"]) / self.scene.frame_time)
            self.grab = None

    # ---------------------------------------------------------------- panel
    def draw_panel(self):
        if not self.panel:
            return
        gui = self.window.get_gui()
        sc = self.cloth.params
        with gui.sub_window("Tearcloth", 0.01, 0.01, 0.36, 0.66):
            gui.text(f"scene {sc.name}: {sc.n}x{sc.n}, {sc.integrator}")
            gui.text(f"{self.fps:5.1f} FPS  sim {self.sim_ms:5.1f} ms  render {self.render_ms:5.1f} ms")
            changes = {}
            for key, lo, hi in SLIDERS:
                val = getattr(sc, key)
                new = gui.slider_float(key, float(val), lo, max(hi, float(val)))
                if new != val:
                    changes[key] = new
            sub = gui.slider_int("substeps", sc.substeps, 1, max(200, sc.substeps))
            if sub != sc.substeps:
                changes["substeps"], changes["dt"] = sub, sc.frame_time / sub
            if gui.button("explicit Euler" if sc.integrator == "symplectic_euler" else "symplectic Euler"):
                changes["integrator"] = ("explicit_euler" if sc.integrator == "symplectic_euler"
                                         else "symplectic_euler")
            if changes:
                self.cloth.set_params(dataclasses.replace(sc, **changes))
            st = self.last_stats
            if st:
                gui.text(f"particles {st['particles']}  springs {st['springs']}  torn {st['torn']}")
                gui.text(f"max strain {st['max_strain']:.3f}")
                gui.text(f"energy {st['kinetic_energy'] + st['potential_energy']:.4g} J")
            gui.text("  ".join(f"{k}: {v}" for k, v in KEYS[:6]))
            gui.text("  ".join(f"{k}: {v}" for k, v in KEYS[6:]))

    # ---------------------------------------------------------------- loop
    def run(self):
        w = self.window
        self.last_stats = None
        last = time.perf_counter()
        code = 0
        while w.running:
            self.step_once = False
            self.handle_keys()
            self.handle_mouse()
            t0 = time.perf_counter()
            if not self.paused or self.step_once:
                try:
                    self.cloth.step()
                except Unstable as e:
                    print(f"{e}; press r to reset", file=sys.stderr)
                    self.paused = True
            t1 = time.perf_counter()
            self.frame.update(self.strain)
            self.orbit.apply(self.camera)
            self.renderer.draw(self.camera, wireframe=self.wire)
            self.last_stats = self.cloth.stats()
            self.draw_panel()
            w.show()
            t2 = time.perf_counter()
            self.sim_ms, self.render_ms = 1e3 * (t1 - t0), 1e3 * (t2 - t1)
            self.fps = 0.9 * self.fps + 0.1 / max(t2 - last, 1e-6)
            last = t2
            if self.stats:
                row = dict(self.last_stats, sim_ms=self.sim_ms, render_ms=self.render_ms)
                self.stats.write(json.dumps(row) + "\n")
                self.stats.flush()
        if self.stats:
            self.stats.close()
        return code


def run(scene, args):
    return App(scene, args).run()
