"""The interactive window (GGUI). Everything the user does goes through a Session as an input
event, so that --record-input can save it and --headless --replay can play it back."""
import math
import os
import sys
import textwrap
import time

import numpy as np
import taichi as ti

import lessons
import scenes
from cloth.session import Session
from cloth import solvers, tearing
from cloth.runtime import Compiling, say
from cloth.scene import Scene, unit_of
from cloth.sim import Unstable

from . import background
from . import camera as cam_mod
from . import record, render
from .compare import CompareFrame, Copies, parse, widen
from .plots import CURVES, LivePlots
from .stepping import SUBSTEP_CHOICES, advance_substeps, step_line

KEYS = [("LMB", "grab and pull"), ("ctrl+LMB", "cut"), ("RMB", "orbit"),
        ("shift+RMB / MMB", "pan"), ("up / down", "zoom"), ("space", "pause"), ("n", "one frame"),
        ("r", "reset"), ("Tab / shift+Tab", "next / previous scene"), ("s", "strain colours"),
        ("w", "wireframe"), ("y", "draw as yarns"), ("p", "live plots"), ("h", "hide panel"), ("v", "record video"),
        ("Esc", "quit")]
# GGUI 1.7.4 reports letters, space, Tab, Return, BackSpace, Escape, the arrows and the
# modifiers, but no digits, '+', '-', '=' or F-keys: scenes switch with Tab and the panel.
# (key, lowest, highest) of the panel's sliders; the scene's own value widens the range
# the stiffnesses' sliders reach four times the scene's own value (their units differ between
# the membrane and the rope rule)
SLIDERS = [("ks", 0.0, 0.0), ("ks_shear", 0.0, 0.0), ("ks_bend", 0.0, 0.0),
           ("kd", 0.0, 0.2), ("drag", 0.0, 2.0), ("strain_limit", 0.0, 0.5),
           ("tear_strain", 0.0, 1.0), ("wind_coeff", 0.0, 5.0)]
PATH_PICKS = 32             # rays tried along the cursor's path when a press missed
GRAB_RADIUS = 1.5           # grid spacings around the picked particle held by the hand
PANEL_STATS_S = 0.25        # the panel's figures are refreshed this often (every frame with --stats or plots)
CUT_RADIUS = 0.75           # grid spacings around the cursor's hit whose springs the cut tool breaks


class App:
    def __init__(self, scene, args, sets=(), copies=None, hidden=False, compiler=None,
                 child=None):
        self.args, self.hidden = args, hidden
        self.compiler = compiler        # a first window: the app compiling in a second process
        self.child = child              # that second process: hands over once its first frame is done
        self.handed_over = False        # (a first window: the second process took over)
        # the second process opens its window once its first frame is done (show): GGUI in
        # 1.7.4 cannot show a hidden window later, and closing one of two crashes the other
        self.window = None if child else open_window(scene.name, args, hidden)
        self.session = copies or Session(scene, seed=args.seed, sets=sets,
                                         record=bool(args.record_input), loader=scenes.load)
        self.lesson = getattr(args, "lesson_info", None)
        self.substeps_asked = 0         # the panel's "step 1 / 10 / 100 substeps"
        self.stats = record.open_stats(args.stats)
        self.paused, self.strain, self.wire, self.panel = False, False, False, True
        self.plots = None
        self.fps, self.sim_ms, self.render_ms = 0.0, 0.0, 0.0
        self.video, self.video_path = None, None
        self.last_stats, self.stats_at, self.stats_stale = None, 0.0, False
        self.unstable = None            # the instability report, shown in the window
        self.compile_note = None        # what the next frame compiles (before_compile)
        self.drawn = False              # a frame shown yet (the start-up bench reads the line)
        self.plots = args.plots and self.make_plots()
        self.view_for(self.session.cloth)
        # the first frame's block, timed for the next start (a second process or not): "cold"
        # where nothing was filed for it yet (read before the first frame files its own)
        self.timing = None
        if not (hidden or compiler) and getattr(args, "argv", None) is not None:
            self.timing = "warm" if Compiling.last(self.cloth.compile_key()) else "cold"
        if compiler:
            compiler.compiles(self.cloth.describe(), Compiling.hint(self.cloth.compile_key()))

    VIEW = ("paused", "strain", "wire", "panel")

    def view(self):
        """What the first window hands the second process's window: the camera, the switches."""
        return {"orbit": self.orbit.to_dict(), **{k: getattr(self, k) for k in self.VIEW}}

    def show(self, view):
        """The second process's window, opened once its first frame is done, with the view the
        first window had."""
        self.window = open_window(self.cloth.scene.name, self.args, False)
        # (the frame's fields stay: a start in one process allocates them before its first
        # frame too, so a scene Tab brings later has the same fields' ids, and cache keys)
        self.renderer = self.renderer_for(self.window)
        if view:
            self.orbit = cam_mod.Orbit.from_dict(view.pop("orbit"))
            for k, v in view.items():
                if k in self.VIEW and not (k == "paused" and self.unstable):   # (a blow-up pauses)
                    setattr(self, k, v)

    def make_plots(self):
        """One set of live plots, or one along the bottom of each copy's part of the window."""
        cp = self.copies
        if not cp:
            return [LivePlots()]
        w = 1.0 / len(cp.sessions)
        return [LivePlots(box=(k * w + 0.01 * w, 0.02, 0.98 * w, 0.3)) for k in range(len(cp.sessions))]

    def pick(self, origin, direction):
        """(particle, offset of its copy in the picture) under the ray, or (None, None)."""
        cp = self.copies
        if cp is None:
            p = self.cloth.pick(origin, direction)
            return p, np.zeros(3)
        hit = cp.hit(origin, direction)
        return (None, None) if hit is None else (hit[1], cp.offsets[hit[0]])

    @property
    def cloth(self):
        return self.session.cloth

    @property
    def copies(self):
        return self.session if isinstance(self.session, Copies) else None

    def view_for(self, cloth):
        sc = cloth.scene
        self.shown, self.shown_starts = cloth, self.session.starts
        cp = self.copies
        self.fit_frame()
        self.camera = render.make_camera(sc)
        self.orbit = cam_mod.Orbit(*sc.camera)
        if cp:                              # back off until every copy fits
            self.orbit = cam_mod.Orbit(widen(self.camera, sc, cp, self.aspect()), sc.camera[1])
        if self.plots:
            self.plots = self.make_plots()
        self.grab = None
        self.last_stats = None              # the panel's figures: the new cloth's
        self.mouse_prev = None
        self.lmb_held = False
        self.cutting = False
        if self.unstable:                   # reset after a blow-up runs again
            self.unstable, self.paused = None, False

    def fit_frame(self):
        """A frame (and its renderer) for what is shown, with room for the yarns where a
        cloth frays or is drawn as yarns (key y: made when it is first pressed)."""
        cp = self.copies
        self.frame = CompareFrame(cp) if cp else render.Frame(self.cloth)
        self.renderer = self.window and self.renderer_for(self.window)

    def renderer_for(self, window):
        return render.GGUIRenderer(self.frame, self.args.width, self.args.height, window=window)

    def yarns_fit(self):
        cloths = self.copies.cloths if self.copies else [self.cloth]
        return all(k in self.frame.rooms for k, c in enumerate(cloths) if render.wants_yarns(c))

    # ---------------------------------------------------------------- input
    def aspect(self):
        w, h = self.window.get_window_shape() if self.window else (self.args.width, self.args.height)
        return w / max(h, 1)

    def handle_keys(self):
        w, s = self.window, self.session
        shifted = False     # a Shift press queued before the key: a slow frame misses is_pressed
        for e in w.get_events(ti.ui.PRESS):
            k = e.key
            if k == ti.ui.SHIFT:
                shifted = True
            elif k == ti.ui.ESCAPE:
                w.running = False
            elif self.compiler and k not in (" ", "s", "w", "h", ti.ui.UP, ti.ui.DOWN):
                continue                    # (a first window: nothing reaches the cloth)
            elif k == " ":
                self.paused = not self.paused
            elif k == "n":
                self.step_once = True
            elif k == "r":
                s.apply("reset")
            elif k == "s":
                self.strain = not self.strain
            elif k == "w":
                self.wire = not self.wire
            elif k == "y":
                s.apply("set", values={"draw_yarns": int(not s.cloth.params.draw_yarns)})
            elif k == "h":
                self.panel = not self.panel
            elif k == "p":
                self.plots = None if self.plots else self.make_plots()
            elif k == "v":
                self.toggle_video()
            elif k in ("=", "+", ti.ui.UP):
                self.orbit.zoom(0.9)
            elif k in ("-", ti.ui.DOWN):
                self.orbit.zoom(1.1)
            elif k == ti.ui.TAB:
                self.switch_scene(-1 if shifted or w.is_pressed(ti.ui.SHIFT) else 1)
            elif isinstance(k, str) and k.isdigit() and 1 <= int(k) <= len(scenes.ORDER):
                s.apply("scene", name=scenes.ORDER[int(k) - 1])   # where a GGUI reports digits

    def switch_scene(self, step):
        order = scenes.ORDER
        here = order.index(self.cloth.scene.name) if self.cloth.scene.name in order else -1
        self.session.apply("scene", name=order[(here + step) % len(order)])

    def handle_mouse(self):
        w, s, c = self.window, self.session, self.cloth
        cur = np.array(w.get_cursor_pos(), float)
        prev = self.mouse_prev if self.mouse_prev is not None else cur
        self.mouse_prev = cur
        d = cur - prev
        if (w.is_pressed(ti.ui.RMB) or w.is_pressed(ti.ui.MMB)) and d.any():
            if w.is_pressed(ti.ui.SHIFT) or w.is_pressed(ti.ui.MMB):
                self.orbit.pan(d[0], d[1])
            else:
                self.orbit.rotate(d[0], d[1])
        if self.compiler:
            return
        if w.is_pressed(ti.ui.LMB) and w.is_pressed(ti.ui.CTRL) and self.grab is None:
            if d.any() or not self.cutting:        # on the press, then along the cursor's path
                steps = 1 if not self.cutting else max(1, int(np.abs(d).max() / 0.004))
                self.cutting = True
                for t in np.arange(1, steps + 1) / steps:
                    origin, direction = cam_mod.cursor_ray(self.camera, self.aspect(), prev + t * d)
                    p, off = self.pick(origin, direction)
                    if p is None:
                        continue
                    s.apply("cut", origin=[float(v) for v in origin - off],     # each copy's own
                            direction=[float(v) for v in direction],
                            radius=CUT_RADIUS * c.scene.spacing)
            self.lmb_held = True                   # letting go of ctrl is not a new press
            return
        self.cutting = False
        fresh = not self.lmb_held
        self.lmb_held = w.is_pressed(ti.ui.LMB)
        if self.lmb_held:
            origin, direction = cam_mod.cursor_ray(self.camera, self.aspect(), cur)
            if self.grab is None:
                p, off = self.pick(origin, direction)
                if p is None and fresh and d.any():
                    # a slow frame saw the press only after the cursor had moved on: grab
                    # what lay first on the way from where it was the frame before
                    for t in np.arange(0, PATH_PICKS) / PATH_PICKS:
                        o, dr = cam_mod.cursor_ray(self.camera, self.aspect(), prev + t * d)
                        p, off = self.pick(o, dr)
                        if p is not None:
                            origin, direction = o, dr
                            break
                if p is not None and s.apply("grab", particle=p,
                                             radius=GRAB_RADIUS * c.scene.spacing):
                    anchor = c.positions()[p].astype(float) + off    # in the picture
                    self.grab = {"anchor": anchor, "normal": -direction, "target": anchor,
                                 "prev": anchor, "offset": off}
            else:
                g = self.grab
                target = cam_mod.drag_target(origin, direction, g["anchor"], g["normal"])
                if not np.allclose(target, g["target"]):
                    g["prev"], g["target"] = g["target"], target
                    # the same target relative to each copy's placement (--compare)
                    s.apply("drag", target=[float(v) for v in target - g["offset"]])
        elif self.grab is not None:
            g = self.grab
            vel = (g["target"] - g["prev"]) / self.cloth.params.frame_time
            s.apply("release", velocity=[float(v) for v in vel])
            self.grab = None

    # ---------------------------------------------------------------- panel
    def before_compile(self, s):
        """A cloth's first frame compiles its solver (seconds warm, minutes cold) and the window
        cannot redraw meanwhile (Taichi holds the GIL): draw the cloth once first, with a note
        of what compiles, then step. A first window (ui/background.py) draws the cloth still
        instead until the second process has taken over. True: draw this frame without
        stepping. No input event: the motion does not depend on it."""
        cp = self.compiler
        if cp is not None:
            if cp.state == "ready":
                cp.hand_over(self.view())
            if cp.state in ("shown", "ended"):
                self.window.running, self.handed_over = False, True
                if cp.state == "shown":
                    cp.handed()
                return True
            cp.drawing()
            self.compile_note = cp.note()
            time.sleep(background.DRAW_S)
            return True
        cloths = self.copies.cloths if self.copies else [s.cloth]
        waiting = [c for c in cloths if c.compiles_next()]
        if not waiting or self.paused and not self.step_once or self.window is None:
            self.compile_note = None
            return False
        if self.compile_note:           # drawn once: compile now (the next frame's step)
            return False
        c = waiting[0]
        self.compile_note = (f"compiling {c.describe()}: {Compiling.hint(c.compile_key())}; "
                             f"the window waits until it is done")
        return True

    def draw_panel(self):
        gui = self.window.get_gui()
        if self.compile_note:
            with gui.sub_window("Compiling", 0.3, 0.02, 0.68, 0.1):
                for part in wrap(self.compile_note, 90):
                    gui.text(part)
        if self.compiler:
            return
        sc = self.cloth.params
        if self.unstable:                    # the report, where the user looks, reset one key away
            with gui.sub_window("Unstable", 0.3, 0.02, 0.68, 0.16):
                for part in wrap(self.unstable, 90):
                    gui.text(part)
                gui.text("paused: press r to reset (or change the step in the panel)")
                if gui.button("reset"):
                    self.session.apply("reset")
        self.draw_labels(gui)
        if not self.panel:
            return
        with gui.sub_window("Tearcloth", 0.005, 0.01, 0.27, 0.74):
            gui.text(f"scene {sc.name}: {sc.n}x{sc.n}   (Tab: next)")
            for name in scenes.ORDER:
                if gui.button(("* " if name == sc.name else "  ") + "scene " + name) and name != sc.name:
                    self.session.apply("scene", name=name)
            gui.text(f"{self.fps:5.1f} FPS  sim {self.sim_ms:5.1f} ms  render {self.render_ms:5.1f} ms")
            changes = {}
            for name in solvers.NAMES:
                label = ("* " if name == sc.integrator else "  ") + name
                if gui.button(label) and name != sc.integrator:
                    changes["integrator"] = name
            for k, c in enumerate(self.copies.cloths if self.copies else [self.cloth]):
                head = f"{k + 1}: " if self.copies else ""
                gui.text(f"{head}{c.params.integrator}:")
                gui.text("   " + step_line(c, wait=False))
            for k in SUBSTEP_CHOICES if not self.args.record_input else ():   # not an input event
                if gui.button(f"step {k} substep{'s' if k > 1 else ''}"):
                    self.substeps_asked = k
            for key, lo, hi in SLIDERS:
                val = float(getattr(sc, key))
                top = max(hi, val, 4.0 * float(getattr(self.cloth.scene, key)))
                new = gui.slider_float(slider_label(key, sc), val, lo, top)
                if new != val:
                    changes[key] = new
            info = solvers.info(sc.integrator)
            for key, lo, hi in info.sliders:        # the solver's own (its registry entry)
                val = getattr(sc, key)
                if isinstance(lo, int):
                    new = gui.slider_int(key, val, lo, max(hi, val))
                else:
                    new = gui.slider_float(slider_label(key, sc), float(val), lo, max(hi, val))
                if new != val:
                    changes[key] = new
            if info.uses_cg:
                solver = self.cloth.solver_of(sc.integrator)
                if solver is not None:
                    gui.text(f"CG: {solver.iterations} iterations, residual {solver.residual:.1e}")
            sub = gui.slider_int("substeps", sc.substeps, 1, max(200, sc.substeps))
            if sub != sc.substeps:
                changes["substeps"], changes["dt"] = sub, sc.frame_time / sub
            gui.text(f"dt = {sc.dt * 1e3:.4f} ms (frame / substeps)")
            speed = float(np.linalg.norm(sc.wind))
            heading = math.degrees(math.atan2(sc.wind[2], sc.wind[0])) if speed else 0.0
            new_speed = gui.slider_float("wind m/s", speed, 0.0, max(20.0, speed))
            new_heading = gui.slider_float("wind heading", heading, -180.0, 180.0)
            if new_speed != speed or new_heading != heading:
                r = math.radians(new_heading)
                changes["wind"] = [new_speed * math.cos(r), 0.0, new_speed * math.sin(r)]
            on = bool(sc.self_collision)    # compiled in or out: the switch builds a new cloth
            if gui.checkbox("self-collision (restarts)", on) != on:
                changes["self_collision"] = int(not on)
            fray = tearing.info(sc.tear_model).yarns    # another tear model: a new cloth too
            if gui.checkbox("fray into yarns (restarts)", fray) != fray and not sc.tethers:
                changes["tear_model"] = (Scene.tear_model if fray else   # the default's, or one that frays
                                         next(t.name for t in tearing.MODELS.values() if t.yarns))
            if changes:
                if changes.get("tear_strain", sc.tear_strain) > 0 and not self.cloth.features.tearing:
                    changes.pop("tear_strain")
                self.session.apply("set", values=changes)
            st = self.last_stats
            if st:
                gui.text(f"particles {st['particles']}  springs {st['springs']}  torn {st['torn']}")
                gui.text(f"max strain {st['max_strain']:.3f}")
                gui.text(f"energy {st['kinetic_energy'] + st['potential_energy']:.4g} J")
            if self.plots:
                gui.text("plots (p): " + ", ".join(f"{name} {word}"
                                                   for _, name, _, word in CURVES))
            if self.video:
                gui.text(f"recording {self.video_path}")
            for i in range(0, len(KEYS), 3):
                gui.text("  ".join(f"{k}: {v}" for k, v in KEYS[i:i + 3]))
            if not self.args.record_input:  # a lesson is a new run: not an input event
                gui.text("lessons:")
                for les in lessons.all_lessons():
                    here = self.lesson is not None and self.lesson.name == les.name
                    if gui.button(("* " if here else "  ") + les.name) and not here:
                        self.start_lesson(les)

    def draw_labels(self, gui):
        """The lesson's title and what to look for, and each copy's label over it."""
        if self.lesson:
            with gui.sub_window("Lesson", 0.3, 0.01, 0.68, 0.1):
                gui.text(self.lesson.title)
                for part in wrap("look for: " + self.lesson.look_for, 95):
                    gui.text(part)
        cp = self.copies
        if cp:                      # numbered left to right, as they stand in the window
            with gui.sub_window("Copies, left to right", 0.3, 0.12, 0.68, 0.04 + 0.025 * len(cp.labels)):
                for k, label in enumerate(cp.labels):
                    if k in cp.frozen:
                        gui.text(f"{k + 1}: {label}   {cp.frozen[k]}", color=(1.0, 0.35, 0.3))
                    else:
                        gui.text(f"{k + 1}: {label}")

    def start_lesson(self, les):
        """Another lesson from the panel: its scene, settings and copies, in this window."""
        sc = scenes.load(les.scene)
        sc = sc.with_overrides(list(les.sets)) if les.sets else sc
        self.lesson = les
        self.session.close()            # the old cloths' fields now (Session.drop_cloth)
        if les.compare:
            self.session = Copies(sc, parse(les.compare, sc), seed=self.args.seed,
                                  interactive=True, loader=scenes.load)
        else:
            self.session = Session(sc, seed=self.args.seed, sets=list(les.sets),
                                   loader=scenes.load)
        if les.plots and not self.plots:
            self.plots = True

    def step_substeps(self, k):
        """The panel's step control: pause, then k substeps of every running copy."""
        self.paused = True
        cloths = [c for i, c in enumerate(self.copies.cloths) if i not in self.copies.frozen] \
            if self.copies else [self.cloth]
        for i, c in enumerate(cloths):
            try:
                advance_substeps(c, k)
            except Unstable as e:
                if self.copies:
                    self.copies.frozen[self.copies.cloths.index(c)] = f"blew up: frozen ({e.frame})"
                else:
                    self.unstable = str(e)
        return True

    def frame_rows(self, stepped, now):
        """This frame's stats rows where --stats or the plots take every frame's, else [];
        the panel's figures (last_stats) from them, or refreshed PANEL_STATS_S apart and on
        the first frame that does not step (a row costs about 11 ms at 72 x 72, numpy over
        every spring: that frame takes as much longer, every copy's with --compare)."""
        every = bool(self.stats or self.plots)
        self.stats_stale |= stepped
        due = self.last_stats is None or self.stats_stale and (
            every or not stepped or now - self.stats_at >= PANEL_STATS_S)
        if not due:                     # (a paused frame catches the figures up at once)
            return []
        self.stats_stale = False
        rows = self.copies.rows() if self.copies else [record.stats_row(self.cloth)]
        self.last_stats, self.stats_at = rows[0] if rows else record.stats_row(self.cloth), now
        for row in rows if self.plots else ():
            self.plots[row.get("copy", 0)].add(row)
        return rows if stepped and every else []

    def toggle_video(self):
        if self.video:
            self.video.close()
            print(f"wrote {self.video_path}", file=sys.stderr)
            self.video = None
            return
        os.makedirs("recordings", exist_ok=True)
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.video_path = os.path.join("recordings", f"{self.cloth.scene.name}-{stamp}.mp4")
        self.video = record.open_writer(self.video_path, self.cloth.scene.fps)

    # ---------------------------------------------------------------- loop
    def run(self, frames=None):
        """The window's loop until Escape or the close button (or `frames` passes of it)."""
        w, s = self.window, self.session
        last = time.perf_counter()
        orbit_sent = None
        try:
            while (w is None or w.running) and (frames is None or frames > 0):
                frames = frames and frames - 1
                s = self.session            # (a lesson from the panel brings another)
                self.step_once = False
                if not self.hidden and w:   # (a hidden window has no events)
                    self.handle_keys()
                if s.cloth is not self.shown or s.starts != self.shown_starts:   # reset, scene
                    self.view_for(s.cloth)
                if not self.hidden and w:
                    self.handle_mouse()
                o = self.orbit.to_dict()
                if o != orbit_sent:
                    s.apply("camera", orbit=o)
                    orbit_sent = o
                t0 = time.perf_counter()
                stepped = False
                if self.before_compile(s):
                    pass                    # this frame draws the cloth and says what compiles
                elif self.substeps_asked:
                    stepped = self.step_substeps(self.substeps_asked)
                    self.substeps_asked = 0
                elif not self.paused or self.step_once:
                    try:
                        s.step()
                        stepped = True
                    except Unstable as e:
                        print(f"{e}; press r to reset", file=sys.stderr)
                        self.unstable = str(e)
                        self.paused = True
                t1 = time.perf_counter()
                if stepped and self.timing:
                    background.remember(self.args, t1 - t0, self.timing == "cold")
                    self.timing = None
                taking_over = self.child and (stepped or self.unstable)
                if taking_over:                 # the second process: its window takes over
                    self.frame.update(self.strain)      # (the drawing kernels compiled first)
                    self.frame.ggui_buffers()
                    view = self.child.ready()
                    if view is None:            # (the first window has gone: so has the user)
                        break
                    self.show(view)
                    w, t1 = self.window, time.perf_counter()
                if not self.yarns_fit():    # drawn as yarns (key y): room for the tubes
                    self.fit_frame()
                self.frame.update(self.strain)
                self.orbit.apply(self.camera)
                self.renderer.draw(self.camera, wireframe=self.wire)
                t_rows = time.perf_counter()
                rows = self.frame_rows(stepped, t_rows)
                t_rows = time.perf_counter() - t_rows       # (not the render's: as the recorder's)
                for p in self.plots or ():
                    p.draw_canvas(w.get_canvas(), *w.get_window_shape())
                if self.video:
                    record.append_frame(self.video, render._to_rgb8(w.get_image_buffer_as_numpy()))
                self.draw_panel()
                if self.hidden:             # (offscreen: show() would crash; this renders)
                    w.get_image_buffer_as_numpy()
                else:
                    w.show()
                if taking_over:                 # (drawn: the first window may close)
                    self.child.shown()
                    self.child = None
                if not self.drawn:
                    self.drawn = True
                    say("window: the first frame is drawn")
                t2 = time.perf_counter()
                self.sim_ms, self.render_ms = 1e3 * (t1 - t0), 1e3 * (t2 - t1 - t_rows)
                self.fps = 0.9 * self.fps + 0.1 / max(t2 - last, 1e-6)
                last = t2
                if self.stats and stepped:
                    for row in rows:
                        self.stats.write(dict(row, sim_ms=self.sim_ms, render_ms=self.render_ms))
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
        finally:
            self.close()
        return 0

    def close(self):
        if self.video:
            self.video.close()
            print(f"wrote {self.video_path}", file=sys.stderr)
        if self.stats:
            self.stats.close()
        if self.args.record_input:
            self.session.save(self.args.record_input)
            print(f"wrote {self.args.record_input} ({self.session.tick} frames, "
                  f"{len(self.session.events)} events)", file=sys.stderr)


def slider_label(key, sc):
    """A slider's name with its unit in this scene (the label ImGui shows)."""
    unit = unit_of(key, sc)
    return f"{key} ({unit})" if unit else key


def wrap(text, width):
    return textwrap.wrap(text, width) or [""]


def open_window(name, args, hidden):
    try:
        return ti.ui.Window(f"Tearcloth - {name}", (args.width, args.height), vsync=not hidden,
                            show_window=not hidden)
    except RuntimeError as e:
        raise SystemExit(f"main.py: error: cannot open a window ({e}); on a machine "
                         f"without a display use --headless --out FILE.mp4") from None


def run(scene, args, sets=(), copies=None):
    """The app until it ends. Where its first frame blocked the window for long last time (or
    never ran here), a first window stays live while the app compiles in a second process
    that then takes over (ui/background.py); this process exits with that one's code."""
    import copy
    argv = getattr(args, "argv", None)
    if getattr(args, "app_child", False):
        return App(scene, args, sets, copies, child=background.Child.of_environment()).run()
    if argv is None or not background.wanted(args):
        return App(scene, args, sets, copies).run()
    cp = background.Compiler(argv)
    first = copy.copy(args)
    first.stats = first.record_input = None         # (the second process writes them)
    try:
        app = App(scene, first, sets, copies, compiler=cp)
        code = app.run()
        app.window.destroy()
    except BaseException:                           # (the first window failed: so does the start)
        cp.stop()
        raise
    if not app.handed_over:                         # quit in the first window
        cp.stop()
        return code
    if code == 130:                                 # (interrupted on the hand-over's frame)
        cp.interrupt()
    return cp.wait()                                # (also its code if it ended first)


def precompile(scene, args):
    """What `python main.py --scene NAME` compiles, in a hidden window: the cloth drawn, then
    two frames (main.py --precompile runs this in a fresh process a scene, as the app starts,
    so that the kernels go into Taichi's cache under the keys a start looks for)."""
    code = App(scene, args, hidden=True).run(frames=3)
    background.remember(args, 0.0, True)    # (the next start finds what it needs compiled)
    return code
