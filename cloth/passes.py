"""The passes of a substep, shared by every solver and every path (Bartels 2014, the seed:
sections 2 to 5). In order:

    integrate            the solver's own: forces (seed eq. 3, 4) and one time step
                         (eq. 7, eq. 10, BDF2 or XPBD)
    limit_strain         Provot's constraints, Gauss-Seidel, colour by colour
    correct_velocities   v += (x - x_before) / h for what the constraints moved
    tethers              long-range attachments to the pins (cloth/tethers.py)
    self_collide         particles kept apart (cloth/selfcollision.py)
    collide              projection onto ground, spheres, boxes (Mueller et al. 2007)
    find_tears           the tear model's candidates

Each pass is a ti.func so that a solver can run a whole substep as one kernel launch; a
solver whose integration needs several launches (CG, XPBD's sweeps) runs the rest through
`after_integration`. A fast path (the one-pass `advance`, the SIMD lanes) is a faster form of
the same passes, built from the same functions of cloth/physics.py.
"""
import numpy as np
import taichi as ti

from .model import Family
from .physics import (drag_coefficient, ground_contact, project_box, sphere_contact, spring_force,
                      push_only, spring_stiffness, strain_correction, tether_bound, wind_coefficient)

SPEED_LIMIT = 200.0     # m/s: no cloth here moves that fast unless the integration blew up
SUBSTEP = ("integrate", "limit_strain", "correct_velocities", "tethers", "self_collide", "collide",
           "find_tears")


def runs(name, features, sweeps, tear):
    """Does pass `name` of SUBSTEP run in this cloth's substep? (its Features; sweeps: Provot's
    sweeps compiled, tear: the tear search). Both paths ask: Physics.constraint_passes and
    Lanes.substep run the passes after the integration in SUBSTEP's order."""
    return {"integrate": True, "limit_strain": sweeps > 0, "correct_velocities": sweeps > 0,
            "tethers": features.tethers, "self_collide": features.self_collision,
            "collide": features.colliders, "find_tears": bool(tear)}[name]


@ti.data_oriented
class Physics:
    """The forces, constraints and checks of one cloth: model, state, live parameters and
    the hand, read in kernels. `tears` is the tear model (or None), whose candidate search is
    the last pass."""

    # More forces on a particle beside gravity, drag and wind: ti.funcs f(m, v0, v1, v2) ->
    # (f0, f1, f2) of its mass and velocity, componentwise (one particle or SIMD lanes), that
    # both sums below add (docs/architecture.md, "Add a force"). Read as kernels compile (set
    # it before a cloth's first step); the implicit solvers take them explicitly (no Jacobian).
    # None ships; a test adds one.
    forces = ()

    def __init__(self, model, state, params, hand, g):
        self.model, self.state, self.params, self.hand = model, state, params, hand
        self.real = model.real
        self.features = model.features
        self.tears = None
        self.allow_lanes = True     # Cloth(lanes=False): Euler and XPBD grids stay step by step
        # positions before the constraints, for correct_velocities
        self.x_pre = g.vector(3, model.real, model.capacity) if model.features.strain_limit else None
        self.bad = g.field(ti.i32, ())
        # long-range attachments (cloth/tethers.py): each particle's pin and rest distance
        self.tethers = None
        if model.features.tethers:
            from .tethers import Tethers
            self.tethers = Tethers(model.top, model.capacity, model.scene.spacing)
            self.tether_anchor = g.field(ti.i32, model.capacity)    # -1: none
            self.tether_len = g.field(model.real, model.capacity)
        self.selfc = None
        if model.features.self_collision:
            from .selfcollision import SelfCollision
            self.selfc = SelfCollision(model, state, params, hand, g,
                                       model.scene.self_gap_target)

    def reset_tethers(self):
        """Every tether as built (Cloth.reset)."""
        t = self.tethers
        t.reset()
        self.tether_anchor.from_numpy(t.anchor.astype(np.int32))
        self.tether_len.from_numpy(t.length.astype(self.model.np_real))
        self._cut(np.full(1, -1, np.int32))             # compiled now, not at the first tear

    def cut_tethers(self, splits):
        """A tear's splits cut tethers (Tethers.cut): the particles cut, now free of them."""
        cut = self.tethers.cut(splits)
        if cut:
            self._cut(np.asarray(cut, np.int32))
        return cut

    @ti.kernel
    def _cut(self, parts: ti.types.ndarray()):
        ti.loop_config(serialize=True)
        for k in range(parts.shape[0]):
            if parts[k] >= 0:
                self.tether_anchor[parts[k]] = -1
                self.tether_len[parts[k]] = 0.0

    # ---------------------------------------------------------------- forces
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
            if self.model.intact[None]:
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
        n = ti.static(self.model.n)
        i, j = p // n, p % n
        xp, vp, kd = x[p], v[p], self.params.kd[None]
        fp = ti.zero(xp)
        for o in ti.static(stencil):
            di, dj, fam = ti.static(o[0], o[1], o[2])
            L = self.real(o[3])     # a typed constant: full precision in a float64 cloth
            if 0 <= i + di < n and 0 <= j + dj < n:
                q = p + di * n + dj
                mem = ti.static(self.features.membrane)
                k = spring_stiffness(self.params.k_family[None][fam], fam, L, mem)
                fp += spring_force(xp, x[q], vp, v[q], k, kd, L, push_only(fam, mem))
        return fp

    @ti.func
    def spring_k_kd(self, s):
        """k and kd of listed spring s: its family's rule (physics.spring_stiffness) times its
        share of a torn edge (model.share)."""
        m = self.model
        fam = m.spring_family[s]
        r = m.share(s)
        k = spring_stiffness(self.params.k_family[None][fam], fam, m.spring_L[s], self.features.membrane)
        return r * k, r * self.params.kd[None]

    @ti.func
    def list_springs(self, p, x: ti.template(), v: ti.template()):
        """Springs from p's packed list (-1 ends it), as tearing leaves them."""
        m = self.model
        xp, vp = x[p], v[p]
        fp = ti.zero(xp)
        for k in range(m.max_springs):
            e = m.adj[p, k]
            if e < 0:
                break
            s = e >> 1
            q = m.spring_b[s] if (e & 1) == 0 else m.spring_a[s]
            ks, kd = self.spring_k_kd(s)
            fp += spring_force(xp, x[q], vp, v[q], ks, kd, m.spring_L[s],
                               push_only(m.spring_family[s], self.features.membrane))
        return fp

    @ti.func
    def external_force(self, p, vp):
        """Gravity, drag, wind (seed eq. 3) and `forces` on p, as a vector. (add_external is
        the same sum by components, for the lanes; this form keeps the step-by-step path's
        bits: LLVM's fast-math reassociation orders the components' sums otherwise, 3e-11
        relative in float64 on `flag` over 24 frames.)"""
        mp = self.model.m[p]
        prm = self.params
        fp = mp * prm.gravity[None]
        if ti.static(self.features.drag):
            fp += -drag_coefficient(mp, prm.drag[None], vp[0], vp[1], vp[2],
                                    self.features.quadratic_drag) * vp
        if ti.static(self.features.wind):
            if prm.wind_on[None]:
                n = self.state.normal[p]
                fp += wind_coefficient(n[0], n[1], n[2], vp[0], vp[1], vp[2], prm.wind[None],
                                       prm.wind_coeff[None]) * n
        for force in ti.static(self.forces):
            g0, g1, g2 = force(mp, vp[0], vp[1], vp[2])
            fp += ti.Vector([g0, g1, g2], self.real)
        return fp

    @ti.func
    def add_external(self, start: ti.template(), m, v0, v1, v2, n0, n1, n2, wind: ti.template()):
        """Gravity, drag, where `wind` wind on the area-weighted normal n (seed eq. 3), and
        `forces` on a particle of mass m and velocity v, plus the force components `start`
        (or None), by components: SIMD lanes or one particle (solvers/lanes.py's chunks and
        extras)."""
        prm = self.params
        g = prm.gravity[None]
        f0, f1, f2 = m * g[0], m * g[1], m * g[2]
        if ti.static(start):
            f0, f1, f2 = f0 + start[0], f1 + start[1], f2 + start[2]
        if ti.static(self.features.drag):
            s = drag_coefficient(m, prm.drag[None], v0, v1, v2, self.features.quadratic_drag)
            f0, f1, f2 = f0 - s * v0, f1 - s * v1, f2 - s * v2
        if ti.static(wind):
            c = wind_coefficient(n0, n1, n2, v0, v1, v2, prm.wind[None], prm.wind_coeff[None])
            f0, f1, f2 = f0 + c * n0, f1 + c * n1, f2 + c * n2
        for force in ti.static(self.forces):
            g0, g1, g2 = force(m, v0, v1, v2)
            f0, f1, f2 = f0 + g0, f1 + g1, f2 + g2
        return f0, f1, f2

    @ti.kernel
    def compute_normals(self):
        """Per-particle area-weighted normal / 3: a third of each incident triangle's area
        along its normal (used by wind, seed eq. 3, and for shading)."""
        m = self.model
        x = ti.static(self.state.x)
        ti.loop_config(serialize=m.loops.heavy)
        for p in range(m.live_particles[None]):
            acc = ti.Vector.zero(self.real, 3)
            for k in range(ti.static(m.max_tris)):
                t = m.vt[p, k]
                if t >= 0:
                    a, b, c = m.tri[3 * t], m.tri[3 * t + 1], m.tri[3 * t + 2]
                    acc += (x[b] - x[a]).cross(x[c] - x[a]) / 6.0
            self.state.normal[p] = acc

    # ---------------------------------------------------------------- constraints
    @ti.func
    def constraint_passes(self, sweeps: ti.template(), tear: ti.template()):
        """Everything after the integration, in SUBSTEP's order, each where `runs` says:
        Provot's sweeps and the velocity correction, tethers, self-collision, collisions, the
        tear check (returns its candidates)."""
        n = 0
        for name in ti.static(SUBSTEP[1:]):
            if ti.static(not runs(name, self.features, sweeps, tear)):
                pass
            elif ti.static(name == "limit_strain"):
                self.limit_strain_pass(sweeps)
            elif ti.static(name == "correct_velocities"):
                self.correct_velocities_pass()
            elif ti.static(name == "tethers"):
                self.tether_pass()
            elif ti.static(name == "self_collide"):
                self.selfc.pass_()
            elif ti.static(name == "collide"):
                self.collide_pass()
            else:
                n = self.tears.find_pass()
        return n

    @ti.kernel
    def after_integration(self, save_x: ti.template(), sweeps: ti.template(),
                          tear: ti.template()) -> ti.i32:
        """The constraint passes for a solver that integrated in kernels of its own
        (save_x: first keep x for the velocity correction)."""
        if ti.static(save_x and sweeps > 0):
            self.save_x_pre_pass()
        return self.constraint_passes(sweeps, tear)

    @ti.func
    def save_x_pre_pass(self):
        ti.loop_config(serialize=self.model.loops.light)
        for p in range(self.model.live_particles[None]):
            self.x_pre[p] = self.state.x[p]

    @ti.func
    def limit_strain_pass(self, sweeps: ti.template()):
        """`sweeps` Gauss-Seidel sweeps of Provot's strain limit over structural and shear
        springs, colour by colour (no two springs of a colour share a particle: no races).
        Small colours run as one serial loop over the sweeps; colours worth threads get one
        parallel loop each, the sweeps unrolled (more code to compile, so only there)."""
        tau = self.params.strain_limit[None]
        if ti.static(self.model.loops.colours):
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
        m = self.model
        for c in ti.static(range(m.colour_count)):
            for s in range(m.colour_begin[c], m.colour_end[c]):
                if m.spring_alive[s]:
                    self.limit_spring(s, tau)
        if ti.static(self.features.tearing):
            ti.loop_config(serialize=True)
            for s in range(m.spring_count, m.live_springs[None]):
                if m.spring_alive[s] and m.spring_family[s] < Family.BEND:     # in-plane
                    self.limit_spring(s, tau)

    @ti.func
    def limit_spring(self, s, tau):
        """Provot's correction of spring s, split by inverse mass (see strain_correction)."""
        m = self.model
        x = ti.static(self.state.x)
        a, b = m.spring_a[s], m.spring_b[s]
        wa, wb = self.hand.inv_mass(m.w, a), self.hand.inv_mass(m.w, b)
        dc = strain_correction(x[a], x[b], wa, wb, m.spring_L[s], tau)
        x[a] += wa * dc
        x[b] -= wb * dc

    @ti.func
    def correct_velocities_pass(self):
        """After position constraints: v += (x - x_before) / h (Provot 1995; Mueller 2007)."""
        h = self.params.dt[None]
        m, st = self.model, self.state
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            if self.hand.moves_freely(m.w, p):
                st.v[p] += (st.x[p] - self.x_pre[p]) / h

    @ti.func
    def tether_pass(self):
        """Long-range attachments (Kim et al. 2012): a free particle farther from its pin than
        its rest distance goes back onto that sphere and loses the outward part of its
        velocity; per particle, the pins fixed: no order to keep."""
        m, st = self.model, self.state
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            a = self.tether_anchor[p]
            if a >= 0 and self.hand.moves_freely(m.w, p):
                d = st.x[p] - st.x[a]
                L = self.tether_len[p]
                f, g = tether_bound(d.dot(d), st.v[p].dot(d), L, L > 0)
                st.x[p] += f * d
                st.v[p] -= g * d

    # ---------------------------------------------------------------- collisions
    @ti.func
    def collide_particle(self, xp, vp, mu):
        """Project out of the ground, spheres and boxes, cancel the inward velocity, apply
        Coulomb friction (constraint projection, Mueller et al. 2007); for a free particle."""
        m = self.model
        moving = True
        if ti.static(self.features.ground):
            xp[1], vp[0], vp[1], vp[2] = ground_contact(xp[1], vp[0], vp[1], vp[2], moving,
                                                        m.ground_y[None], mu)
        for i in ti.static(range(self.features.spheres)):
            xp[0], xp[1], xp[2], vp[0], vp[1], vp[2] = sphere_contact(
                xp[0], xp[1], xp[2], vp[0], vp[1], vp[2], moving, m.sphere_c[i], m.sphere_r[i], mu)
        for i in ti.static(range(self.features.boxes)):
            xp, vp = project_box(xp, vp, m.box_lo[i], m.box_hi[i], mu)
        return xp, vp

    @ti.func
    def collide_pass(self):
        """Collisions for every free particle (see collide_particle)."""
        m, st = self.model, self.state
        mu = self.params.friction[None]
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            if self.hand.moves_freely(m.w, p):
                st.x[p], st.v[p] = self.collide_particle(st.x[p], st.v[p], mu)

    # ---------------------------------------------------------------- checks
    @ti.kernel
    def find_nonfinite(self) -> ti.i32:
        """Smallest index of a particle whose x or v is NaN or infinite, or that moves faster
        than SPEED_LIMIT (a blow-up that Provot's limit keeps finite), else -1."""
        m, st = self.model, self.state
        self.bad[None] = NONE_BAD
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            if blown_up(st.x[p], st.v[p], self.real):
                ti.atomic_min(self.bad[None], p)
        return first_bad(self.bad[None])


NONE_BAD = 2147483647   # the blow-up check's start: no particle yet


@ti.func
def blown_up(x, v, real: ti.template()):
    """A particle whose x or v is NaN or infinite, or that moves faster than SPEED_LIMIT."""
    return nonfinite(x.sum() + v.sum(), real) or v.dot(v) > SPEED_LIMIT ** 2


@ti.func
def first_bad(b):
    """The blow-up check's answer: the smallest bad index, or -1 for none."""
    r = b
    if r == NONE_BAD:
        r = -1
    return r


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
