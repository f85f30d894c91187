"""The simulation: a model, a state, the live parameters, the hand, a solver and a tear model,
put together from a scene, and one step.

    model   what stays fixed after building (cloth/model.py; tear models edit it)
    state   positions and velocities (cloth/state.py)
    live    the values sliders change (cloth/params.py); `params` is the Scene they came from
    hand    what the mouse or a scripted drag holds (cloth/hand.py)
    solver  one of cloth/solvers (the registry in cloth/solvers/__init__.py)
    tearing one of cloth/tearing, or None where the scene cannot tear

A substep is the pass list of cloth/passes.py; `Cloth` is the narrow API the window, the
recorder, the benchmarks and the tests use: step, grab/drag_to/release, pick, stats, views.
"""
import dataclasses
import sys

import numpy as np
import taichi as ti

from . import grid as grid_mod
from . import solvers, tearing
from .fields import FieldGroup, group_of
from .hand import Hand
from .model import Family, Features, Model
from .params import LiveParams, family_stiffness
from .passes import SPEED_LIMIT, Physics
from .physics import stiffness_np
from .runtime import Compiling
from .state import State
from .tearing.fray import YARN
from .views import Views

NO_PARTICLE = -1


def reuse(pool, scene, build, *key):
    """A cloth for `scene` out of `pool` (a dict, or None: a new one): build() makes it the
    first time for a configuration (the scene but its dt and substeps, and `key`); later it is
    handed back reset to its start at this scene's step, which are live values, so nothing
    compiles again (every Cloth compiles its own kernels). A pool serves one Taichi program."""
    if pool is None:
        return build()
    k = (dataclasses.replace(scene, dt=0.0, substeps=0), *key)
    c = pool.get(k)
    if c is None:
        c = pool[k] = build()
    else:
        c.scene = scene
        c.reset()
    return c


class Unstable(RuntimeError):
    """The state became non-finite; carries the frame and the first bad particle."""

    def __init__(self, frame, particle, scene):
        self.frame, self.particle = frame, particle
        hint = ("use symplectic_euler or a smaller dt" if solvers.info(scene.integrator).explicit_update
                else "lower dt or the stiffness (ks), or raise substeps")
        super().__init__(
            f"unstable: non-finite state or a speed over {SPEED_LIMIT:g} m/s at frame {frame} "
            f"(particle {particle}) with "
            f"integrator={scene.integrator} dt={scene.dt:g} substeps={scene.substeps}; {hint}")


class Cloth:
    """A cloth built from a scene (or any Topology). `interactive`: compile wind and tearing
    so the app's sliders can switch them on. `lanes=False` keeps an Euler or XPBD grid off the SIMD
    lanes (solvers/lanes.py), on the step-by-step path: the reference the benchmarks and tests
    compare the lanes with."""

    def __init__(self, scene, topology=None, real=ti.f32, seed=0, interactive=False, lanes=True):
        self.scene, self.real, self.interactive = scene, real, interactive
        top = topology if topology is not None else grid_mod.grid(scene, np.random.default_rng(seed))
        self.top = top
        f = self.features = Features.of(scene, interactive, top)
        self.info = solvers.info(scene.integrator)
        lists = (topology is not None or f.tearing or f.strain_limit or self.info.reads_lists)
        g = FieldGroup()            # every field of this cloth in one tree (cloth/fields.py)
        self.groups = [g]
        self.model = Model(scene, top, real, f, spring_lists=lists, grid=topology is None, g=g)
        cap = self.model.capacity
        self.state = State(cap, real, g)
        self.live = LiveParams(real, g)
        self.hand = Hand(cap, real, g)
        self.physics = Physics(self.model, self.state, self.live, self.hand, g)
        self.physics.allow_lanes = lanes
        self.views = Views(self.model, self.state, self.model.grid_stencil, g)
        self._solvers = {}
        self._make_solver(scene.integrator, g)
        self.tearing = None
        if f.tearing:
            self.tearing = tearing.make(scene.tear_model, self.model, self.state, self.live,
                                        self.hand, g)
            self.tearing.on_change = self.notify_model_changed
        self.physics.tears = self.tearing
        g.finalize()
        for s in self._solvers.values():
            s.ready()
        self.frame, self.topology_version = 0, -1
        self._first_frame = True
        self.reset()

    def close(self):
        """Free this cloth's fields (it cannot be used afterwards)."""
        for grp in self.groups + [grp for s in self._solvers.values() for grp in s.groups]:
            grp.destroy()
        self.groups = []

    def __del__(self):
        try:
            self.close()
        except Exception:   # noqa: BLE001 - interpreter shutdown: Taichi may be gone already
            pass

    # ---------------------------------------------------------------- parts
    @property
    def params(self):
        """The Scene whose values the cloth runs with now (set_params changes it)."""
        return self.live.scene

    def _make_solver(self, name, g=None):
        cls = solvers.solver_class(name)
        if cls not in self._solvers:
            if g is None:           # made after the cloth's fields: a tree of its own
                inst, grp = group_of(lambda gg: cls(self.physics, gg))
                self.groups.append(grp)
                inst.ready()
            else:
                inst = cls(self.physics, g)
            self._solvers[cls] = inst
        return self._solvers[cls]

    @property
    def solver(self):
        """The solver of the integrator the cloth runs now; one instance per class (the app
        may switch: another is made on first use)."""
        return self._make_solver(self.live.scene.integrator)

    def solver_of(self, name):
        """The instance for integrator `name` if it was made, else None."""
        return self._solvers.get(solvers.solver_class(name))

    def reset(self):
        """Back to the scene's start: rest positions, no tear, nothing held, scene values."""
        self.model.reset()
        x = self.top.rest
        rest = np.pad(x, ((0, self.model.capacity - len(x)), (0, 0))).astype(self.model.np_real)
        self.state.x.from_numpy(rest)
        self.state.v.fill(0)
        self.hand.release()
        if self.physics.tethers is not None:
            self.physics.reset_tethers()
        if self.physics.selfc is not None:
            self.physics.selfc.reset(rest)
        self.live.scene = None
        self.set_params(self.scene)
        self.frame, self.time = 0, 0.0
        self.topology_version += 1      # only grows: a renderer of the torn mesh rebuilds
        if self.tearing is not None:
            self.tearing.reset()
        for s in self._solvers.values():
            s.reset()
            s.restart()

    def set_params(self, sc):
        """Take a scene's live values (no recompilation); a new integrator takes over at the
        next step."""
        old = self.live.scene
        self.live.set(sc)
        if old is not None and old.dt != sc.dt:
            for s in self._solvers.values():
                s.restart()

    def notify_model_changed(self, change):
        """A tear model changed the topology: copies inherit their parents' state (every field
        the state keeps, solvers' history included), solvers drop what they cached, and the
        renderers rebuild their indices (topology_version)."""
        if change.splits:
            parents, children = zip(*change.splits)
            self.state.copy_particles(parents, children)
            if self.physics.tethers is not None:    # a tear cuts the tethers across it
                change.tethers_cut = self.physics.cut_tethers(change.splits)
            if self.physics.selfc is not None:      # the copies join the neighbour lists
                self.physics.selfc.rebuild_soon()
        if len(change.moves):                       # after the copies: fraying's offsets
            self.state.set_positions(*change.moves)
        for s in self._solvers.values():
            s.notify_model_changed(change)
        self.topology_version += 1

    # ---------------------------------------------------------------- stepping
    def tear_active(self):
        """Is a spring able to break now? (the one place that says so)"""
        sc = self.live.scene
        return bool(self.features.tearing and (sc.tear_strain > 0 or solvers.tears_on_force(sc)))

    def substep(self, s):
        """One substep: the passes of cloth/passes.py (integrate, limit strain, correct
        velocities, collide, find tears), then the tear model's edit if a spring broke."""
        f, prm = self.features, self.live
        sweeps = prm.scene.strain_iters if f.strain_limit else 0
        n = self.solver.substep(s, sweeps, self.tear_active())
        if n:
            self.tear_now(n)

    def tear_now(self, n):
        """The tear model's edit for n candidates, and the news of it; the Change or None."""
        change = self.tearing.apply(n)
        if change is not None:
            self.notify_model_changed(change)
        return change

    def step(self):
        """Advance one frame (substeps x dt). Raises Unstable in the frame the state turns
        non-finite. Wind takes the cloth's normals at the frame's start (seed eq. 3). The
        first frame compiles the solver's kernels, and says so on stderr (runtime.Compiling)."""
        if self._first_frame:
            self._first_frame = False
            with Compiling(self.describe(), self.compile_key()):
                return self.step()
        sc = self.live.scene
        bad = self.run_substeps(sc.substeps)
        self.frame += 1
        self.time += sc.substeps * sc.dt
        if self.physics.selfc is not None and self.frame % 15 == 0:
            # every 15 frames (4 a second at 60 fps): reading the count is a launch, 0.1 ms on
            # the cold cache a window frame starts on
            said = self.physics.selfc.check_dropped()
            if said:
                print(said, file=sys.stderr)
        if bad >= 0:
            raise Unstable(self.frame, bad, sc)

    def run_substeps(self, k):
        """k substeps as one frame of k (the hand moves to its target over them): the whole
        frame on the lanes where the solver has them, else substep by substep. The frame
        count, the clock and raising Unstable are the caller's (step, or the panel's
        step 1 / 10 / 100). Returns the blow-up check: the first particle whose state is not
        finite or runs away (Physics.find_nonfinite; the lanes' on their way back), or -1."""
        solver = self.solver
        if self.features.wind and self.live.wind_blows:
            self.physics.compute_normals()
        bad = solver.step_frame(k, self.tear_active(), self.tear_now)
        if bad is None:
            moving = self.hand.start_frame() is not None
            for s in range(k):
                if moving:
                    self.hand.at_substep(s, k)
                self.substep(s)
            solver.end_frame(k)
            bad = self.physics.find_nonfinite()
        self.hand.end_frame()
        return bad

    def compiles_next(self):
        """Does the next frame compile the solver's kernels (the first frame of this cloth)?"""
        return self._first_frame

    def describe(self):
        """What a first frame compiles, in words: "the tear scene (72 x 72, lanes x16 serial)"."""
        n = self.top.n
        return f"the {self.live.scene.name} scene ({n} x {n}, {self.path()})"

    def compile_key(self):
        """What decides which kernels a frame compiles, as one line (runtime.Compiling's
        estimates are filed under it)."""
        sc = self.live.scene
        return "|".join(str(v) for v in (sc.name, self.top.n, sc.integrator, self.path(),
                                          self.real, self.interactive, self.features,
                                          ti.lang.impl.current_cfg().arch.name))

    # ---------------------------------------------------------------- interaction
    def particle_at(self, u, v):
        """Index of the particle nearest grid coordinate (u, v) in [0, 1]^2."""
        n = self.top.n
        i, j = round(u * (n - 1)), round(v * (n - 1))
        hit = np.nonzero((self.top.grid_ij[:, 0] == i) & (self.top.grid_ij[:, 1] == j))[0]
        return int(hit[0])

    def grab(self, p, radius=0.0):
        """Hold particle p, and every free particle within `radius` (m) of it, kinematically
        until release(); a pinned particle cannot be grabbed."""
        if self.hand.holding:
            self.release()
        w = self.model.w.to_numpy()[: self.model.live_particles[None]]
        if w[p] == 0:
            return False
        x = self.positions()
        near = np.nonzero((np.linalg.norm(x - x[p], axis=1) <= radius) & (w > 0))[0]
        self.hand.hold([int(p)] + [int(q) for q in near if q != p], x)
        return True

    def drag_to(self, target):
        """Move the hand to target over the next frame's substeps."""
        self.hand.move_to(target)

    def release(self, velocity=None):
        """Let go; held particles keep the given (mouse) velocity, or the one they moved with."""
        if not self.hand.holding:
            return
        if velocity is not None:
            for q in self.hand.ids:
                self.state.v[q] = velocity
        self.hand.release()

    def pick(self, origin, direction):
        """The particle under a ray: the nearest triangle's (Views.pick), or a yarn particle
        (fraying) within a thread's thickness of the ray and nearer than that triangle."""
        p = self.views.pick(origin, direction)
        ids = self.tearing.yarn_particles() if self.tearing is not None else ()
        if len(ids):
            o = np.asarray(origin, float)
            d = np.asarray(direction, float) / np.linalg.norm(direction)
            x = self.positions().astype(np.float64)
            rel = x[ids] - o
            t = rel @ d
            off = np.linalg.norm(rel - t[:, None] * d, axis=1)
            reach = max(self.params.yarn_gap, 0.5 * self.params.spacing)
            ok = np.nonzero((t > 0) & (off <= reach))[0]
            if len(ok):
                k = ok[np.argmin(t[ok])]
                if p is None or t[k] <= (x[p] - o) @ d:
                    return int(ids[k])
        return p

    def cut(self, origin, direction, radius):
        """The cut tool: break, through the tear model, every structural and shear spring whose
        midpoint lies within `radius` (m) of where the ray first hits the cloth. Returns the
        number of springs broken (0 on a miss, or where the cloth cannot tear)."""
        if self.tearing is None:
            return 0
        p = self.pick(origin, direction)
        if p is None:
            return 0
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        x = self.positions().astype(np.float64)
        hit = np.asarray(origin, float) + ((x[p] - origin) @ d) * d
        a, b, _, fam, alive = self.springs()
        mid = 0.5 * (x[a] + x[b])
        near = np.nonzero(alive & (fam < 2) & (np.linalg.norm(mid - hit, axis=1) <= radius))[0]
        order = near[np.argsort(np.linalg.norm(mid[near] - hit, axis=1), kind="stable")]
        change = self.tearing.cut_springs(order)
        if change is None:
            return 0
        self.notify_model_changed(change)
        return change.breaks

    # ---------------------------------------------------------------- views and stats
    def path(self):
        """Which substep code runs (see solvers/euler.py); the other solvers: 'step by step'."""
        s = self.solver
        return s.path()

    @property
    def live_particles(self):
        """The 0-D field of the live particle count (split copies included)."""
        return self.model.live_particles

    def positions(self):
        return self.state.positions(self.model.live_particles[None])

    def velocities(self):
        return self.state.velocities(self.model.live_particles[None])

    def springs(self):
        return self.model.springs()

    def yarn_segments(self, whole=False):
        """For the springs as built: their ends now and which to draw as yarns: fraying's
        yarns (tear_model=fray), or every live one where the whole cloth is drawn as yarns."""
        S0 = len(self.top.springs)
        t = self.tearing
        if t is not None:                          # its numpy mirrors: no copy from the fields
            a, b, alive = t.ends[:S0, 0], t.ends[:S0, 1], t.alive[:S0]
        else:
            a, b, _, _, alive = self.springs()
            a, b, alive = a[:S0], b[:S0], alive[:S0]
        if whole:
            return a, b, alive
        kind = t.kind if t is not None else None   # fraying's: draw its yarns
        return a, b, (alive & (kind[:S0] == YARN)) if kind is not None else np.zeros(S0, bool)

    def spring_strains(self, families=(0, 1, 2)):
        x = self.positions().astype(np.float64)
        a, b, L, fam, alive = self.springs()
        keep = alive & np.isin(fam, families)
        d = np.linalg.norm(x[a[keep]] - x[b[keep]], axis=1)
        return d / np.maximum(L[keep], 1e-12) - 1.0

    def memory(self):
        """Bytes in Taichi fields (every part's), and the minimum a cloth needs: positions and
        velocities (2 x 3 reals a particle), springs (two ends and a rest length) and
        triangles (three indices)."""
        total = 0
        parts = [self.model, self.state, self.live, self.hand, self.physics, self.views,
                 *self._solvers.values(), *(s.lanes for s in self._solvers.values()),
                 self.tearing]
        for owner in parts:
            for f in vars(owner).values() if owner is not None else ():
                if isinstance(f, ti.Field):
                    size = _bytes(f.dtype)
                    if isinstance(f, ti.MatrixField):
                        size *= f.n * f.m
                    total += size * int(np.prod(f.shape) if f.shape else 1)
        r = np.dtype(self.model.np_real).itemsize
        m = self.model
        need = 6 * r * m.particle_count + (8 + r) * m.spring_count + 12 * m.triangle_count
        return {"total": total, "minimum": need}

    def stats(self):
        """One stats row of the command-line contract (float64, computed with numpy)."""
        sc = self.live.scene
        x = self.positions().astype(np.float64)
        v = self.velocities().astype(np.float64)
        m = self.model.m.to_numpy()[: len(x)].astype(np.float64)
        a, b, L, fam, alive = self.springs()
        ks = stiffness_np(family_stiffness(sc), fam, L, self.features.membrane)
        ks = ks * self.model.shares()
        length = np.linalg.norm(x[a] - x[b], axis=1)
        strain = np.where(alive, length / np.maximum(L, 1e-12) - 1.0, 0.0)
        stretch = alive & (fam != Family.BIND)      # a fraying binding's stretch is not strain
        acts = alive & ~(self.features.membrane & (fam == 2) & (length > L))   # bend springs only push
        elastic = 0.5 * np.sum(np.where(acts, ks * (length - L) ** 2, 0.0))
        finite = bool(np.isfinite(x).all() and np.isfinite(v).all())
        return {
            "scene": sc.name,
            "frame": self.frame,
            "t": self.time,
            "dt": sc.dt,
            "substeps": sc.substeps,
            "particles": int(len(x)),
            "springs": int(alive.sum()),
            "torn": self.tearing.breaks if self.tearing is not None else 0,
            "max_strain": float(strain[stretch].max()) if stretch.any() else 0.0,
            "mean_strain": float(strain[stretch].mean()) if stretch.any() else 0.0,
            "kinetic_energy": float(0.5 * np.sum(m * np.sum(v * v, axis=1))),
            "potential_energy": float(np.sum(m * sc.gravity * x[:, 1]) + elastic),
            "penetration": float(self.penetration(x)),
            "finite": finite,
            **({"self_gap": self.physics.selfc.smallest_gap()} if self.physics.selfc is not None else {}),
            **(self.tearing.stats() if self.tearing is not None else {}),
        }

    def penetration(self, x=None):
        """Deepest particle inside a collider (m), measured against the true surfaces."""
        sc = self.live.scene
        x = self.positions().astype(np.float64) if x is None else x
        depth = np.zeros(len(x))
        if sc.ground is not None:
            depth = np.maximum(depth, sc.ground - x[:, 1])
        for s in sc.spheres:
            depth = np.maximum(depth, s.radius - np.linalg.norm(x - np.asarray(s.center), axis=1))
        for bx in sc.boxes:
            lo, hi = np.asarray(bx.lo), np.asarray(bx.hi)
            inside = np.minimum(x - lo, hi - x).min(axis=1)
            depth = np.maximum(depth, inside)
        return float(depth.max()) if len(depth) else 0.0

    # ---- the fields the renderers and tests read, by their old names
    x = property(lambda self: self.state.x)
    v = property(lambda self: self.state.v)
    m = property(lambda self: self.model.m)
    w = property(lambda self: self.model.w)
    tri = property(lambda self: self.model.tri)
    vt = property(lambda self: self.model.vt)
    adj = property(lambda self: self.model.adj)
    base_color = property(lambda self: self.model.base_color)
    render_x = property(lambda self: self.views.render_x)
    render_n = property(lambda self: self.views.render_n)
    render_color = property(lambda self: self.views.render_color)
    capacity = property(lambda self: self.model.capacity)
    particle_count = property(lambda self: self.model.particle_count)
    spring_count = property(lambda self: self.model.spring_count)
    triangle_count = property(lambda self: self.model.triangle_count)
    spring_lists = property(lambda self: self.model.spring_lists)
    held_ids = property(lambda self: self.hand.ids)

    def compute_normals(self):
        self.physics.compute_normals()

    def update_render(self, strain_colors, tear_strain):
        self.views.update_render(strain_colors, tear_strain)


def _bytes(dtype):
    return {ti.f32: 4, ti.f64: 8, ti.i32: 4, ti.i64: 8, ti.u8: 1}[dtype]

