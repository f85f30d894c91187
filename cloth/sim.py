"""The cloth: Taichi fields for a mass-spring particle grid and one kernel per physical step.

A substep reads like the algorithm: compute_normals (only with wind), accumulate_forces,
integrate, limit_strain and correct_velocities (only with Provot limiting), collide (only with
colliders). Features a scene does not use are compiled out with ti.static.
"""

from dataclasses import dataclass

import numpy as np
import taichi as ti

from . import grid as grid_mod
from .lanes import Lanes, lane_width
from .scene import FORCE_INTEGRATORS
from .physics import (drag_force, project_box, project_sphere, spring_force,
                      strain_correction, sweep_box, wind_force)

EXPLICIT, SYMPLECTIC, IMPLICIT, XPBD = 0, 1, 2, 3
INTEGRATOR_IDS = {"explicit_euler": EXPLICIT, "symplectic_euler": SYMPLECTIC,
                  "implicit_euler": IMPLICIT, "xpbd": XPBD}
NO_PARTICLE = -1
SPEED_LIMIT = 200.0     # m/s: no cloth here moves that fast unless the integration blew up

# On the CPU backend each parallel loop costs a thread-pool round trip (about 0.1 ms measured
# on the 2-core CI machine), more than a light loop over thousands of particles takes serially.
# Loops run serially below these sizes; on a GPU they always run in parallel.
PARALLEL_MIN_HEAVY = 2048      # loops that gather over springs (per-element work ~ 12 springs)
PARALLEL_MIN_LIGHT = 65536     # loops with a few flops per element
PARALLEL_MIN_LANES = 65536     # lane substeps (cloth/lanes.py): below, a whole frame runs serially


class Unstable(RuntimeError):
    """The state became non-finite; carries the frame and the first bad particle."""

    def __init__(self, frame, particle, scene):
        self.frame, self.particle = frame, particle
        hint = ("use symplectic_euler or a smaller dt" if scene.integrator == "explicit_euler"
                else "lower dt or the stiffness (ks), or raise substeps")
        super().__init__(
            f"unstable: non-finite state or a speed over {SPEED_LIMIT:g} m/s at frame {frame} "
            f"(particle {particle}) with "
            f"integrator={scene.integrator} dt={scene.dt:g} substeps={scene.substeps}; {hint}")


@dataclass(frozen=True)
class Features:
    """What a scene uses; each one off is compiled out of the kernels."""
    wind: bool
    drag: bool
    quadratic_drag: bool
    strain_limit: bool
    ground: bool
    spheres: int
    boxes: int
    tearing: bool

    @classmethod
    def of(cls, scene, interactive=False):
        """interactive: the app compiles wind and tearing into every scene, so that their
        sliders act at once; a value of 0 then skips the work at run time."""
        return cls(wind=interactive or (any(c != 0 for c in scene.wind) and scene.wind_coeff > 0),
                   drag=scene.drag > 0, quadratic_drag=scene.drag_model == "quadratic",
                   strain_limit=scene.strain_limit > 0 and scene.strain_iters > 0,
                   ground=scene.ground is not None, spheres=len(scene.spheres),
                   boxes=len(scene.boxes),
                   tearing=interactive or scene.tear_strain > 0 or (
                       scene.integrator == "xpbd" and scene.tear_force > 0))


@ti.data_oriented
class Cloth:
    """A cloth built from a scene (or any Topology). API: step(), grab/drag/release,
    stats(), read-only numpy views (positions(), velocities()), render fields."""

    def __init__(self, scene, topology=None, real=ti.f32, seed=0, interactive=False):
        self.scene = scene
        self.real = real
        top = topology if topology is not None else grid_mod.grid(scene, np.random.default_rng(seed))
        self.top = top
        self.interactive = interactive
        self.features = Features.of(scene, interactive)
        P0, S0, T = len(top.rest), len(top.springs), len(top.triangles)
        self.particle_count, self.spring_count, self.triangle_count = P0, S0, T
        # Tearing adds particles (split vertices) and springs (twins along a new boundary)
        # into spare slots allocated here, once.
        spare = scene.tear_capacity if self.features.tearing else 0.0
        P, S = P0 + int(np.ceil(spare * P0)), S0 + int(np.ceil(spare * S0))
        self.capacity, self.spring_capacity = P, S

        # A grid that cannot tear gathers its springs from fixed offsets (no lists to read),
        # and without constraints between particles a substep is one pass (advance).
        f = self.features
        # implicit Euler and XPBD read per-spring lists (the app may switch to them: tearing
        # is compiled in there, which keeps the lists anyway)
        forces_only = scene.integrator in FORCE_INTEGRATORS
        # every grid has its stencil; a grid that can tear reads it only while intact
        self.grid_stencil = _stencil(top, scene) if topology is None else None
        self.stencil = self.grid_stencil if not f.tearing and forces_only else None
        self.fused = not (f.strain_limit or f.tearing or f.wind) and forces_only
        # Spring lists in fields: for Provot's sweeps, tearing and non-grid topologies; a grid
        # without them keeps its springs in the stencil alone (stats read the numpy topology).
        self.spring_lists = self.stencil is None or f.strain_limit

        # State that changes every step (SoA): positions (m), velocities (m/s), forces (N).
        self.x = ti.Vector.field(3, real, P)
        self.v = ti.Vector.field(3, real, P)
        self.f = None if self.fused else ti.Vector.field(3, real, P)
        self.x_pre = ti.Vector.field(3, real, P) if self.features.strain_limit else None
        self.w = ti.field(real, P)            # inverse mass (1/kg); 0 = pinned or grabbed
        self.m = ti.field(real, P)            # mass (kg)
        self.live_particles = ti.field(ti.i32, ())

        # Springs: ends, rest length (m), family; `alive` lets tearing cut them.
        Sf = max(1, S) if self.spring_lists else 1
        self.live_springs = ti.field(ti.i32, ())
        self.spring_a = ti.field(ti.i32, Sf)
        self.spring_b = ti.field(ti.i32, Sf)
        self.spring_L = ti.field(real, Sf)
        self.spring_family = ti.field(ti.i32, Sf)
        self.spring_alive = ti.field(ti.i32, Sf)
        # colour ranges: structural and shear first (Provot visits those), then bend (XPBD
        # visits all)
        self.all_colours = list(top.colours) + list(top.bend_colours or [])
        self.colour_count = len(top.colours)
        self.colour_begin = ti.field(ti.i32, max(1, len(self.all_colours)))
        self.colour_end = ti.field(ti.i32, max(1, len(self.all_colours)))
        self.implicit = self.xpbd = None      # their solvers' fields, made when first used

        # Per-particle adjacency, for gathers without float atomics (deterministic).
        deg = np.bincount(top.springs.ravel(), minlength=P) if S0 else np.zeros(P, int)
        self.max_springs = max(1, int(deg.max()) if P else 1) + (4 if spare else 0)
        self.adj = ti.field(ti.i32, (P if self.spring_lists else 1, self.max_springs))  # 2s+end
        tdeg = np.bincount(top.triangles.ravel(), minlength=P) if T else np.zeros(P, int)
        self.max_tris = max(1, int(tdeg.max()) if T else 1)
        self.vt = ti.field(ti.i32, (P, self.max_tris))           # incident triangles, -1 empty
        self.tri = ti.field(ti.i32, max(1, 3 * T))               # flat, as GGUI wants indices
        self.normal = ti.Vector.field(3, real, P)                # area-weighted normal / 3

        # Values the panel changes live: 0-D fields, never compile-time constants.
        self.k_family = ti.Vector.field(3, real, ())   # ks, ks_shear, ks_bend (N per strain)
        self.kd = ti.field(real, ())
        self.drag = ti.field(real, ())
        self.gravity = ti.Vector.field(3, real, ())
        self.wind = ti.Vector.field(3, real, ())
        self.wind_coeff = ti.field(real, ())
        self.wind_on = ti.field(ti.i32, ())
        self.dt = ti.field(real, ())
        self.integrator = ti.field(ti.i32, ())
        self.strain_limit = ti.field(real, ())
        self.friction = ti.field(real, ())
        self.grabbed = ti.field(ti.i32, ())            # the particle under the hand, or -1
        self.held = ti.field(ti.i32, P)                # 1: moved by the hand (w = 0)
        self.hold_offset = ti.Vector.field(3, real, P) # from the hand's goal (m)
        self.grab_goal = ti.Vector.field(3, real, ())
        self.bad = ti.field(ti.i32, ())
        self.pick_key = ti.field(ti.i64, ())
        self.intact = ti.field(ti.i32, ())              # 1 until the first tear (Tearing.push)

        self.sphere_c = ti.Vector.field(3, real, max(1, f.spheres))
        self.sphere_r = ti.field(real, max(1, f.spheres))
        self.box_lo = ti.Vector.field(3, real, max(1, f.boxes))
        self.box_hi = ti.Vector.field(3, real, max(1, f.boxes))
        self.ground_y = ti.field(real, ())

        # Render views (float32, as GGUI draws them).
        self.render_x = ti.Vector.field(3, ti.f32, P)
        self.render_n = ti.Vector.field(3, ti.f32, P)
        self.render_color = ti.Vector.field(3, ti.f32, P)
        self.base_color = ti.Vector.field(3, ti.f32, P)

        if self.features.tearing:       # candidates of find_overstrained, one substep's worth
            self.candidate_capacity = 4096
            self.cand = ti.field(ti.i32, self.candidate_capacity)
            self.cand_strain = ti.field(real, self.candidate_capacity)
            self.n_cand = ti.field(ti.i32, ())
            self.tear_strain = ti.field(real, ())
        arch = ti.lang.impl.current_cfg().arch
        cpu = arch in (ti.x64, ti.arm64)
        # On the CPU the fused substep of an untearable grid runs W particles an iteration
        # (cloth/lanes.py); box colliders need the swept test and stay on the scalar path.
        width = lane_width(arch, real, top.n) if self.fused and self.stencil and not f.boxes else None
        self.serial_lanes = P < PARALLEL_MIN_LANES
        self.lanes = Lanes(self, width) if width else None
        # the second state buffer of `advance`; with lanes only a grabbed frame needs it
        self.x_b = self.v_b = None
        if self.fused and self.lanes is None:
            self._second_buffer()
        self.serial_heavy = cpu and P < PARALLEL_MIN_HEAVY
        self.serial_light = cpu and max(P, S) < PARALLEL_MIN_LIGHT
        widest = max([e - b for b, e in self.all_colours] or [0])
        self.serial_colours = cpu and widest < PARALLEL_MIN_LIGHT     # one colour's springs
        self.frame = 0
        self.reset()

    # ---------------------------------------------------------------- set-up
    def _second_buffer(self):
        if self.x_b is None:
            self.x_b = ti.Vector.field(3, self.real, self.capacity)
            self.v_b = ti.Vector.field(3, self.real, self.capacity)

    def reset(self):
        top, sc = self.top, self.scene
        P, S, real = self.capacity, self.spring_capacity, self._np_real
        self.x.from_numpy(_pad(top.rest, P).astype(real))
        self.v.fill(0)
        self.m.from_numpy(_pad(top.mass, P).astype(real))
        self.w.from_numpy(_pad(np.where(top.pinned, 0.0, 1.0 / top.mass), P).astype(real))
        self.live_particles[None] = self.particle_count
        self.live_springs[None] = self.spring_count
        if self.spring_count and self.spring_lists:
            self.spring_a.from_numpy(_pad(top.springs[:, 0], S).astype(np.int32))
            self.spring_b.from_numpy(_pad(top.springs[:, 1], S).astype(np.int32))
            self.spring_L.from_numpy(_pad(top.rest_length, S).astype(real))
            self.spring_family.from_numpy(_pad(top.family, S).astype(np.int32))
            self.spring_alive.from_numpy(_pad(np.ones(self.spring_count, np.int32), S))
        for c, (b, e) in enumerate(self.all_colours):
            self.colour_begin[c], self.colour_end[c] = b, e
        if self.spring_lists:
            self.adj.from_numpy(_adjacency(top.springs, P, self.max_springs, encode_end=True))
        self.vt.from_numpy(_adjacency(top.triangles, P, self.max_tris, encode_end=False))
        if self.triangle_count:
            self.tri.from_numpy(top.triangles.ravel().astype(np.int32))
        for i, s in enumerate(sc.spheres):
            self.sphere_c[i], self.sphere_r[i] = s.center, s.radius + sc.thickness
        for i, b in enumerate(sc.boxes):
            self.box_lo[i] = [c - sc.thickness for c in b.lo]
            self.box_hi[i] = [c + sc.thickness for c in b.hi]
        self.ground_y[None] = (sc.ground or 0.0) + sc.thickness
        self.base_color.from_numpy(_pad(_checker(top), P))
        self.grabbed[None] = NO_PARTICLE
        self.held.fill(0)
        self.held_ids, self._held_w = [], []
        self.set_params(sc)
        self.frame = 0
        self.time = 0.0
        self.topology_version = 0
        self.intact[None] = 1
        if self.features.tearing:
            from .tearing import Tearing
            self.tearing = Tearing(self)

    @property
    def _np_real(self):
        return np.float64 if self.real == ti.f64 else np.float32

    def set_params(self, sc):
        """Copy a scene's live values into the 0-D fields (no recompilation)."""
        self.params = sc
        self.k_family[None] = (sc.ks, sc.ks_shear, sc.ks_bend)
        self.kd[None] = sc.kd
        self.drag[None] = sc.drag
        self.gravity[None] = (0.0, -sc.gravity, 0.0)
        self.wind[None] = sc.wind
        self.wind_coeff[None] = sc.wind_coeff
        self._wind_on = bool(any(c != 0 for c in sc.wind) and sc.wind_coeff > 0)
        self.wind_on[None] = int(self._wind_on)
        self.dt[None] = sc.dt
        self.integrator[None] = INTEGRATOR_IDS[sc.integrator]
        self.strain_limit[None] = sc.strain_limit
        self.friction[None] = sc.friction
        if self.features.tearing:
            self.tear_strain[None] = sc.tear_strain

    # ---------------------------------------------------------------- kernels
    @ti.kernel
    def compute_normals(self):
        """Per-particle area-weighted normal / 3: a third of each incident triangle's area
        along its normal (used by wind, seed eq. 3, and for shading)."""
        ti.loop_config(serialize=self.serial_heavy)
        for p in range(self.live_particles[None]):
            acc = ti.Vector.zero(self.real, 3)
            for k in range(ti.static(self.max_tris)):
                t = self.vt[p, k]
                if t >= 0:
                    a, b, c = self.tri[3 * t], self.tri[3 * t + 1], self.tri[3 * t + 2]
                    acc += (self.x[b] - self.x[a]).cross(self.x[c] - self.x[a]) / 6.0
            self.normal[p] = acc

    # ---- the physics of one particle, shared by the step-by-step kernels and `advance`
    @ti.func
    def force_on(self, p, x: ti.template(), v: ti.template(), stencil: ti.template()):
        """F = gravity + drag + wind (seed eq. 3) + springs with dampers (seed eq. 4) on p,
        read from x, v only: gathered per particle, so thread order does not matter.
        `stencil`: the grid's spring offsets, or None to read the per-particle lists. A grid
        that can tear reads the stencil while it is intact and the lists after its first
        tear: a branch at run time, so the first tear compiles nothing."""
        vp = v[p]
        fp = self.external_force(p, vp)
        if ti.static(stencil and self.features.tearing):
            if self.intact[None]:
                fp += self.stencil_springs(p, x, v, stencil)
            else:
                fp += self.list_springs(p, x, v)
        elif ti.static(stencil):
            fp += self.stencil_springs(p, x, v, stencil)
        else:
            fp += self.list_springs(p, x, v)
        return fp

    @ti.func
    def stencil_springs(self, p, x: ti.template(), v: ti.template(), stencil: ti.template()):
        """Springs of an intact grid: neighbours and rest lengths follow from the offsets."""
        n = ti.static(self.top.n)
        i, j = p // n, p % n
        xp, vp, kd = x[p], v[p], self.kd[None]
        fp = ti.zero(xp)
        for o in ti.static(stencil):
            di, dj, fam = ti.static(o[0], o[1], o[2])
            L = self.real(o[3])     # a typed constant: full precision in a float64 cloth
            if 0 <= i + di < n and 0 <= j + dj < n:
                q = p + di * n + dj
                k = self.k_family[None][fam] / L
                fp += spring_force(xp, x[q], vp, v[q], k, kd, L)
        return fp

    @ti.func
    def list_springs(self, p, x: ti.template(), v: ti.template()):
        """Springs from p's packed list (-1 ends it), as tearing leaves them."""
        xp, vp, kd = x[p], v[p], self.kd[None]
        fp = ti.zero(xp)
        for k in range(self.max_springs):
            e = self.adj[p, k]
            if e < 0:
                break
            s = e >> 1
            q = self.spring_b[s] if (e & 1) == 0 else self.spring_a[s]
            L = self.spring_L[s]
            ks = self.k_family[None][self.spring_family[s]] / ti.max(L, 1e-12)
            fp += spring_force(xp, x[q], vp, v[q], ks, kd, L)
        return fp

    @ti.func
    def external_force(self, p, vp):
        """Gravity, drag and wind on p (seed eq. 3)."""
        mp = self.m[p]
        fp = mp * self.gravity[None]
        if ti.static(self.features.drag):
            fp += drag_force(mp, vp, self.drag[None], self.features.quadratic_drag)
        if ti.static(self.features.wind):
            if self.wind_on[None]:
                fp += wind_force(self.normal[p], vp, self.wind[None], self.wind_coeff[None])
        return fp

    @ti.func
    def integrate_particle(self, p, xp, vp, fp, h, explicit):
        """Explicit Euler (seed eq. 7: x advances with the old v) or symplectic Euler (v first,
        x with the new v). Held particles move with the hand (kinematic, w = 0)."""
        xo, vo = xp, vp
        if self.w[p] > 0:
            a = self.w[p] * fp
            if explicit:
                xo, vo = xp + h * vp, vp + h * a
            else:
                vo = vp + h * a
                xo = xp + h * vo
            for b in ti.static(range(self.features.boxes)):   # no tunnelling through thin boxes
                xo, vo = sweep_box(xp, xo, vo, self.box_lo[b], self.box_hi[b])
        elif self.held[p]:
            xo = self.grab_goal[None] + self.hold_offset[p]
            vo = (xo - xp) / h
        return xo, vo

    @ti.func
    def collide_particle(self, xp, vp, mu):
        """Project out of the ground, spheres and boxes, cancel the inward velocity, apply
        Coulomb friction (constraint projection, Mueller et al. 2007)."""
        if ti.static(self.features.ground):
            gy = self.ground_y[None]
            if xp.y < gy:
                xp.y = gy
                if vp.y < 0:
                    vn = -vp.y
                    vp.y = 0.0
                    vt = ti.Vector([vp.x, 0.0, vp.z])
                    st = vt.norm()
                    if st > 1e-12:
                        vp -= ti.min(1.0, mu * vn / st) * vt
        for i in ti.static(range(self.features.spheres)):
            xp, vp = project_sphere(xp, vp, self.sphere_c[i], self.sphere_r[i], mu)
        for i in ti.static(range(self.features.boxes)):
            xp, vp = project_box(xp, vp, self.box_lo[i], self.box_hi[i], mu)
        return xp, vp

    # ---- kernels, one per physical step; each is a pass (a ti.func) so that `force_substep`
    # can run a whole substep of them in one launch
    @ti.kernel
    def force_substep(self, stencil: ti.template(), sweeps: ti.template(),
                      tear: ti.template()) -> ti.i32:
        """One substep of explicit or symplectic Euler with constraints, each physical step a
        pass of its own, in order: forces, integration, Provot's sweeps and the velocity
        correction, collisions, the tear check (returns its candidates). One launch instead of
        six: on the CPU the launches cost more than a small cloth's work."""
        self.accumulate_forces_pass(stencil)
        self.integrate_pass()
        if ti.static(sweeps > 0):
            self.limit_strain_pass(sweeps)
            self.correct_velocities_pass()
        if ti.static(self.features.ground or self.features.spheres or self.features.boxes):
            self.collide_pass()
        n = 0
        if ti.static(tear):
            n = self.find_overstrained_pass()
        return n

    @ti.func
    def accumulate_forces_pass(self, stencil: ti.template()):
        """Forces into f before any velocity changes (see force_on)."""
        ti.loop_config(serialize=self.serial_heavy)
        for p in range(self.live_particles[None]):
            if self.w[p] > 0:
                self.f[p] = self.force_on(p, self.x, self.v, stencil)

    @ti.func
    def integrate_pass(self):
        """x, v from the forces in f (see integrate_particle)."""
        h = self.dt[None]
        explicit = self.integrator[None] == EXPLICIT
        ti.loop_config(serialize=self.serial_light)
        for p in range(self.live_particles[None]):
            xp, vp = self.integrate_particle(p, self.x[p], self.v[p], self.f[p], h, explicit)
            self.x[p], self.v[p] = xp, vp
            if ti.static(self.features.strain_limit):
                self.x_pre[p] = xp

    @ti.kernel
    def advance(self, xs: ti.template(), vs: ti.template(), xd: ti.template(), vd: ti.template()):
        """A whole substep in one pass for scenes without constraints between particles
        (no strain limit, no tearing, no wind): forces, integration and collisions read the
        state from (xs, vs) and write the next one to (xd, vd), so nothing is read after it
        changed and thread order does not matter."""
        h = self.dt[None]
        explicit = self.integrator[None] == EXPLICIT
        mu = self.friction[None]
        ti.loop_config(serialize=self.serial_heavy)
        for p in range(self.live_particles[None]):
            xp, vp = xs[p], vs[p]
            fp = ti.zero(xp)
            if self.w[p] > 0:
                fp = self.force_on(p, xs, vs, self.stencil)
            xp, vp = self.integrate_particle(p, xp, vp, fp, h, explicit)
            if self.w[p] > 0:
                xp, vp = self.collide_particle(xp, vp, mu)
            xd[p], vd[p] = xp, vp

    @ti.kernel
    def copy_state(self, xs: ti.template(), vs: ti.template(), xd: ti.template(), vd: ti.template()):
        ti.loop_config(serialize=self.serial_light)
        for p in range(self.live_particles[None]):
            xd[p], vd[p] = xs[p], vs[p]

    @ti.kernel
    def limit_strain(self, sweeps: ti.template()):
        self.limit_strain_pass(sweeps)

    @ti.func
    def limit_strain_pass(self, sweeps: ti.template()):
        """`sweeps` Gauss-Seidel sweeps of Provot's strain limit over structural and shear
        springs, colour by colour (no two springs of a colour share a particle: no races).
        Small colours run as one serial loop over the sweeps; colours worth threads get one
        parallel loop each, the sweeps unrolled (more code to compile, so only there)."""
        tau = self.strain_limit[None]
        if ti.static(self.serial_colours):
            ti.loop_config(serialize=True)
            for _ in range(sweeps):
                self.limit_sweep(tau)
        else:
            for _ in ti.static(range(sweeps)):
                self.limit_sweep(tau)

    @ti.func
    def limit_sweep(self, tau):
        """One sweep: each colour's springs, then the twins made by tearing, which belong to
        no colour, in one serial pass."""
        for c in ti.static(range(self.colour_count)):
            for s in range(self.colour_begin[c], self.colour_end[c]):
                if self.spring_alive[s]:
                    self.limit_spring(s, tau)
        if ti.static(self.features.tearing):
            ti.loop_config(serialize=True)
            for s in range(self.spring_count, self.live_springs[None]):
                if self.spring_alive[s] and self.spring_family[s] != 2:
                    self.limit_spring(s, tau)

    @ti.func
    def limit_spring(self, s, tau):
        """Provot's correction of spring s, split by inverse mass (see strain_correction)."""
        a, b = self.spring_a[s], self.spring_b[s]
        wa, wb = self.w[a], self.w[b]
        dc = strain_correction(self.x[a], self.x[b], wa, wb, self.spring_L[s], tau)
        self.x[a] += wa * dc
        self.x[b] -= wb * dc

    @ti.kernel
    def find_overstrained(self) -> ti.i32:
        return self.find_overstrained_pass()

    @ti.func
    def find_overstrained_pass(self):
        """Structural and shear springs still stretched past tear_strain at the end of the
        substep: Provot's limit could not pull them back, so they are overloaded."""
        self.n_cand[None] = 0
        eps = self.tear_strain[None]
        ti.loop_config(serialize=self.serial_light)
        for s in range(self.live_springs[None]):
            if eps > 0 and self.spring_alive[s] and self.spring_family[s] != 2:
                L = self.spring_L[s]
                d = self.x[self.spring_a[s]] - self.x[self.spring_b[s]]
                lim = (1.0 + eps) * L
                if d.dot(d) > lim * lim:       # e > eps without a root for the springs that pass
                    e = d.norm() / L - 1.0
                    k = ti.atomic_add(self.n_cand[None], 1)
                    if k < self.candidate_capacity:
                        self.cand[k], self.cand_strain[k] = s, e
        return self.n_cand[None]

    @ti.kernel
    def save_x_pre(self):
        ti.loop_config(serialize=self.serial_light)
        for p in range(self.live_particles[None]):
            self.x_pre[p] = self.x[p]

    @ti.kernel
    def correct_velocities(self):
        self.correct_velocities_pass()

    @ti.func
    def correct_velocities_pass(self):
        """After position constraints: v += (x - x_before) / h (Provot 1995; Mueller 2007)."""
        h = self.dt[None]
        ti.loop_config(serialize=self.serial_light)
        for p in range(self.live_particles[None]):
            if self.w[p] > 0:
                self.v[p] += (self.x[p] - self.x_pre[p]) / h

    @ti.kernel
    def collide(self):
        self.collide_pass()

    @ti.func
    def collide_pass(self):
        """Collisions for every free particle (see collide_particle)."""
        mu = self.friction[None]
        ti.loop_config(serialize=self.serial_light)
        for p in range(self.live_particles[None]):
            if self.w[p] > 0:
                self.x[p], self.v[p] = self.collide_particle(self.x[p], self.v[p], mu)

    @ti.kernel
    def find_nonfinite(self) -> ti.i32:
        """Smallest index of a particle whose x or v is NaN or infinite, or that moves faster
        than SPEED_LIMIT (a blow-up that Provot's limit keeps finite), else -1."""
        self.bad[None] = 2147483647
        ti.loop_config(serialize=self.serial_light)
        for p in range(self.live_particles[None]):
            vp = self.v[p]
            if nonfinite(self.x[p].sum() + vp.sum(), self.real) or vp.dot(vp) > SPEED_LIMIT ** 2:
                ti.atomic_min(self.bad[None], p)
        r = self.bad[None]
        if r == 2147483647:
            r = -1
        return r

    @ti.kernel
    def update_render(self, strain_colors: ti.i32, tear_strain: ti.f32):
        """Float32 copies for drawing; colour = checker, or strain from blue (rest) to red
        (the tear threshold)."""
        ti.loop_config(serialize=self.serial_heavy)
        for p in range(self.live_particles[None]):
            self.render_x[p] = ti.cast(self.x[p], ti.f32)
            self.render_n[p] = ti.cast(self.normal[p], ti.f32).normalized()
            c = self.base_color[p]
            if strain_colors:
                e = 0.0
                if ti.static(not self.spring_lists):
                    e = self.stencil_strain(p)
                for k in range(ti.static(self.max_springs if self.spring_lists else 0)):
                    code = self.adj[p, k]
                    if code >= 0:
                        s = code >> 1
                        if self.spring_alive[s] and self.spring_family[s] == 0:
                            d = (self.x[self.spring_a[s]] - self.x[self.spring_b[s]]).norm()
                            e = ti.max(e, ti.cast(d / self.spring_L[s] - 1.0, ti.f32))
                r = ti.min(ti.max(e / tear_strain, 0.0), 1.0)
                c = (1.0 - r) * ti.Vector([0.2, 0.45, 0.95]) + r * ti.Vector([0.95, 0.15, 0.1])
            self.render_color[p] = c

    @ti.func
    def stencil_strain(self, p):
        """Largest strain of p's structural springs, read from the grid stencil."""
        n = ti.static(self.top.n)
        i, j = p // n, p % n
        e = 0.0
        for o in ti.static(self.stencil):
            if ti.static(o[2] == 0):
                if 0 <= i + o[0] < n and 0 <= j + o[1] < n:
                    d = (self.x[p] - self.x[p + o[0] * n + o[1]]).norm()
                    e = ti.max(e, ti.cast(d / self.real(o[3]) - 1.0, ti.f32))
        return e

    @ti.kernel
    def pick_triangle(self, o: ti.types.vector(3, ti.f32), d: ti.types.vector(3, ti.f32)) -> ti.i64:
        """Nearest triangle hit by the ray o + t d (Moeller-Trumbore), as a key
        (distance bits << 32 | triangle), the largest i64 on a miss. Packing the distance in the
        high bits lets atomic_min pick the nearest hit whatever the thread order."""
        self.pick_key[None] = ti.i64(0x7FFFFFFFFFFFFFFF)
        for t in range(self.triangle_count):
            a = ti.cast(self.x[self.tri[3 * t]], ti.f32)
            e1 = ti.cast(self.x[self.tri[3 * t + 1]], ti.f32) - a
            e2 = ti.cast(self.x[self.tri[3 * t + 2]], ti.f32) - a
            pv = d.cross(e2)
            det = e1.dot(pv)
            if ti.abs(det) > 1e-12:
                tv = o - a
                u = tv.dot(pv) / det
                qv = tv.cross(e1)
                v = d.dot(qv) / det
                dist = e2.dot(qv) / det
                if u >= 0 and v >= 0 and u + v <= 1 and 0 < dist < 1000.0:
                    q = ti.cast(dist / 1000.0 * 2147483647.0, ti.i64)
                    ti.atomic_min(self.pick_key[None], (q << 32) | ti.cast(t, ti.i64))
        return self.pick_key[None]

    def pick(self, origin, direction):
        """The particle under a ray: the vertex nearest the hit point of the nearest triangle
        hit, or None on a miss."""
        d = np.asarray(direction, np.float32)
        key = self.pick_triangle(np.asarray(origin, np.float32), d / np.linalg.norm(d))
        if key == 0x7FFFFFFFFFFFFFFF:
            return None
        t = key & 0xFFFFFFFF
        verts = self.tri.to_numpy()[3 * t: 3 * t + 3]
        x = self.x.to_numpy()[verts].astype(np.float64)
        hit = np.asarray(origin) + ((key >> 32) / 2147483647.0 * 1000.0) * d / np.linalg.norm(d)
        return int(verts[np.argmin(np.linalg.norm(x - hit, axis=1))])

    # ---------------------------------------------------------------- stepping
    def substep(self, parity=0):
        """One substep; in fused mode `parity` says which buffer holds the state."""
        f, sc = self.features, self.params
        if self.fused:
            self._second_buffer()
            if parity == 0:
                self.advance(self.x, self.v, self.x_b, self.v_b)
            else:
                self.advance(self.x_b, self.v_b, self.x, self.v)
            return
        if f.wind and self._wind_on:
            self.compute_normals()
        if sc.integrator in FORCE_INTEGRATORS:
            n = self.force_substep(self.grid_stencil, sc.strain_iters if f.strain_limit else 0,
                                   bool(f.tearing and sc.tear_strain > 0))
            if n:
                self.tearing.process(n)
            return
        if sc.integrator == "xpbd":
            if self.xpbd is None:
                from .xpbd import XPBD
                self.xpbd = XPBD(self)
            self.xpbd.predict()
            for _ in range(sc.xpbd_iters):
                self.xpbd.solve()
            self.xpbd.velocities()
            if f.strain_limit:          # then Provot, as after the other integrators
                self.save_x_pre()
        else:
            if self.implicit is None:
                from .implicit import Implicit
                self.implicit = Implicit(self)
            self.implicit.step(sc.cg_tol, sc.cg_iters)      # writes x_pre
        if f.strain_limit:
            self.limit_strain(sc.strain_iters)
            self.correct_velocities()
        if f.ground or f.spheres or f.boxes:
            self.collide()
        if f.tearing and (sc.tear_strain > 0 or (sc.integrator == "xpbd" and sc.tear_force > 0)):
            n = self.find_overstrained()
            if sc.integrator == "xpbd" and sc.tear_force > 0:
                n = self.xpbd.find_overloaded(sc.tear_force)
            if n:
                self.tearing.process(n)

    def step(self):
        """Advance one frame (substeps x dt). Raises Unstable in the frame the state turns
        non-finite."""
        sc = self.params
        g = self.grabbed[None]
        start = self._grab_from if g >= 0 else None
        if self.lanes is not None and start is None:
            self.lanes.gather(0)
            if self.serial_lanes:
                self.lanes.advance_lanes_frame(sc.substeps)
            else:
                for s in range(sc.substeps):
                    self.lanes.advance_lanes(s % 2)
            self.lanes.scatter(sc.substeps % 2)
            self._end_frame()
            return
        for s in range(sc.substeps):
            if start is not None:
                self.grab_goal[None] = start + (self._grab_to - start) * ((s + 1) / sc.substeps)
            self.substep(s % 2)
        if self.fused and sc.substeps % 2:       # the last substep wrote the second buffer
            self.copy_state(self.x_b, self.v_b, self.x, self.v)
        if start is not None:
            self._grab_from = self._grab_to
        self._end_frame()

    def _end_frame(self):
        sc = self.params
        self.frame += 1
        self.time += sc.substeps * sc.dt
        bad = self.find_nonfinite()
        if bad >= 0:
            raise Unstable(self.frame, bad, sc)

    # ---------------------------------------------------------------- interaction
    def particle_at(self, u, v):
        """Index of the particle nearest grid coordinate (u, v) in [0, 1]^2."""
        n = self.top.n
        i, j = round(u * (n - 1)), round(v * (n - 1))
        hit = np.nonzero((self.top.grid_ij[:, 0] == i) & (self.top.grid_ij[:, 1] == j))[0]
        return int(hit[0])

    def grab(self, p, radius=0.0):
        """Hold particle p, and every free particle within `radius` (m) of it, kinematically
        (zero inverse mass) until release(); a pinned particle cannot be grabbed."""
        if self.grabbed[None] >= 0:
            self.release()
        if self.w[p] == 0:
            return False
        x = self.positions()
        w = self.w.to_numpy()[: len(x)]
        near = np.nonzero((np.linalg.norm(x - x[p], axis=1) <= radius) & (w > 0))[0]
        ids = [int(p)] + [int(q) for q in near if q != p]
        self.held_ids, self._held_w = ids, [float(w[q]) for q in ids]
        for q in ids:
            self.w[q], self.held[q] = 0.0, 1
            self.hold_offset[q] = (x[q] - x[p]).tolist()
        self.grabbed[None] = p
        self._grab_from = self._grab_to = x[p].astype(float)
        return True

    def drag_to(self, target):
        """Move the hand to target over the next frame's substeps."""
        if self.grabbed[None] >= 0:
            self._grab_to = np.asarray(target, float)

    def release(self, velocity=None):
        """Let go; held particles keep the given (mouse) velocity, or the one they moved with."""
        if self.grabbed[None] < 0:
            return
        for q, wq in zip(self.held_ids, self._held_w):
            self.w[q], self.held[q] = wq, 0
            if velocity is not None:
                self.v[q] = velocity
        self.held_ids, self._held_w = [], []
        self.grabbed[None] = NO_PARTICLE

    # ---------------------------------------------------------------- views and stats
    def path(self):
        """Which substep code runs: 'lanes xW' (cloth/lanes.py; 'serial' when a frame is one
        serial kernel), 'one pass' (advance) or 'step by step' (one kernel a physical step)."""
        if self.lanes is not None:
            return f"lanes x{self.lanes.W}" + (" serial" if self.serial_lanes else "")
        return "one pass" if self.fused else "step by step"

    def memory(self):
        """Bytes in Taichi fields (this cloth's and its lane buffers'), and the minimum a
        cloth needs: positions and velocities (2 x 3 reals a particle), springs (two ends and
        a rest length) and triangles (three indices)."""
        total = 0
        for owner in (self, self.lanes):
            for f in vars(owner).values() if owner is not None else ():
                if isinstance(f, ti.Field):
                    size = _bytes(f.dtype)
                    if isinstance(f, ti.MatrixField):
                        size *= f.n * f.m
                    total += size * int(np.prod(f.shape) if f.shape else 1)
        r = np.dtype(self._np_real).itemsize
        need = (6 * r * self.particle_count + (8 + r) * self.spring_count
                + 12 * self.triangle_count)
        return {"total": total, "minimum": need}

    def positions(self):
        return self.x.to_numpy()[: self.live_particles[None]]

    def velocities(self):
        return self.v.to_numpy()[: self.live_particles[None]]

    def springs(self):
        """Live spring slots as numpy: ends a, b, rest length L (float64), family, alive."""
        if not self.spring_lists:
            top = self.top
            return (top.springs[:, 0], top.springs[:, 1], top.rest_length, top.family,
                    np.ones(len(top.springs), bool))
        S = self.live_springs[None]
        return (self.spring_a.to_numpy()[:S], self.spring_b.to_numpy()[:S],
                self.spring_L.to_numpy()[:S].astype(np.float64),
                self.spring_family.to_numpy()[:S], self.spring_alive.to_numpy()[:S] == 1)

    def spring_strains(self, families=(0, 1, 2)):
        x = self.positions().astype(np.float64)
        a, b, L, fam, alive = self.springs()
        keep = alive & np.isin(fam, families)
        d = np.linalg.norm(x[a[keep]] - x[b[keep]], axis=1)
        return d / np.maximum(L[keep], 1e-12) - 1.0

    def stats(self):
        """One stats row of the command-line contract (float64, computed with numpy)."""
        sc = self.params
        x = self.positions().astype(np.float64)
        v = self.velocities().astype(np.float64)
        m = self.m.to_numpy()[: len(x)].astype(np.float64)
        a, b, L, fam, alive = self.springs()
        ks = np.array([sc.ks, sc.ks_shear, sc.ks_bend])[fam] / np.maximum(L, 1e-12)
        length = np.linalg.norm(x[a] - x[b], axis=1)
        strain = np.where(alive, length / np.maximum(L, 1e-12) - 1.0, 0.0)
        elastic = 0.5 * np.sum(np.where(alive, ks * (length - L) ** 2, 0.0))
        finite = bool(np.isfinite(x).all() and np.isfinite(v).all())
        return {
            "frame": self.frame,
            "t": self.time,
            "particles": int(len(x)),
            "springs": int(alive.sum()),
            "torn": self.tearing.breaks if self.features.tearing else 0,
            "max_strain": float(strain[alive].max()) if alive.any() else 0.0,
            "mean_strain": float(strain[alive].mean()) if alive.any() else 0.0,
            "kinetic_energy": float(0.5 * np.sum(m * np.sum(v * v, axis=1))),
            "potential_energy": float(np.sum(m * sc.gravity * x[:, 1]) + elastic),
            "penetration": float(self.penetration(x)),
            "finite": finite,
        }

    def penetration(self, x=None):
        """Deepest particle inside a collider (m), measured against the true surfaces."""
        sc = self.params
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


@ti.func
def nonfinite(s, real: ti.template()):
    """NaN or infinity, read from the exponent bits: comparisons like s != s are folded
    away under fast math. A sum is non-finite if any term is (or if it overflows)."""
    r = False
    if ti.static(real == ti.f64):
        e = ti.i64(0x7FF0000000000000)
        r = (ti.bit_cast(s, ti.i64) & e) == e
    else:
        r = (ti.bit_cast(s, ti.i32) & 0x7F800000) == 0x7F800000
    return r


def _stencil(top, scene):
    """(di, dj, family, rest length) of every spring a grid particle has, from the grid
    builder's own springs (so both paths see the same springs)."""
    n, out = top.n, []
    a, b = top.springs[:, 0], top.springs[:, 1]
    L = top.rest_length
    for fam in (0, 1, 2):
        sel = top.family == fam
        d = np.stack([b[sel] // n - a[sel] // n, b[sel] % n - a[sel] % n], 1)
        for di, dj in sorted({tuple(int(c) for c in row) for row in d}):
            k = np.nonzero(sel)[0][(d[:, 0] == di) & (d[:, 1] == dj)][0]
            out += [(di, dj, fam, float(L[k])), (-di, -dj, fam, float(L[k]))]
    return tuple(out)


def _bytes(dtype):
    return {ti.f32: 4, ti.f64: 8, ti.i32: 4, ti.i64: 8, ti.u8: 1}[dtype]


def _pad(a, n):
    """a with zero rows appended up to n rows (spare capacity)."""
    a = np.asarray(a)
    out = np.zeros((n,) + a.shape[1:], a.dtype)
    out[: len(a)] = a
    return out


def _adjacency(elements, count, width, encode_end):
    """Per-particle list of incident elements (springs or triangles), -1 padded.
    Springs are encoded 2*s + end so a gather knows which end it is."""
    out = np.full((count, width), -1, np.int32)
    if len(elements) == 0:
        return out
    k = elements.shape[1]
    owner = elements.ravel()
    ids = np.repeat(np.arange(len(elements)), k)
    ends = np.tile(np.arange(k), len(elements))
    code = 2 * ids + ends if encode_end else ids
    order = np.argsort(owner, kind="stable")
    owner, code = owner[order], code[order]
    first = np.searchsorted(owner, np.arange(count))
    slot = np.arange(len(owner)) - first[owner]
    out[owner, slot] = code
    return out


def _checker(top):
    """Checker colours by grid cell, as in Taichi's cloth example (4 x 4 cells)."""
    i, j = top.grid_ij[:, 0], top.grid_ij[:, 1]
    even = ((i // 4 + j // 4) % 2 == 0)[:, None]
    return np.where(even, [0.22, 0.72, 0.52], [1.0, 0.334, 0.52]).astype(np.float32)
