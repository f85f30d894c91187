"""Explicit Euler (seed eq. 7) and symplectic Euler: one force evaluation a substep. One class
serves both; the live parameter `explicit` picks the update, so the panel switches between
them without compiling anything.

Three forms of the same passes, picked once at build:
- lanes (solvers/lanes.py): on the CPU, a grid W particles at a time (SIMD), with Provot's
  limit, tearing, wind, the hand and ground and sphere contacts;
- one pass (`advance`): where no constraint joins particles (no Provot, tearing or wind) and
  lanes do not apply (a GPU, box colliders), forces, integration and collisions per particle
  from one buffer into another;
- step by step (`force_substep`): forces into a buffer, integration, then the shared
  constraint passes (Provot, collisions, the tear check), all in one kernel launch: any
  topology, any backend, every collider.
"""
import taichi as ti

from ..fields import group_of
from ..physics import euler_update, sweep_box
from .lanes import OnLanes


@ti.data_oriented
class Euler(OnLanes):
    def __init__(self, physics, g):
        self.physics = physics
        m = self.model = physics.model
        self.state, self.params, self.hand = physics.state, physics.params, physics.hand
        f = self.features = physics.features
        self.real = m.real
        # A grid that cannot tear gathers its springs from fixed offsets (no lists to read),
        # and without constraints between particles a substep is one pass (advance).
        self.stencil = m.grid_stencil if not f.tearing else None
        self.fused = not (f.strain_limit or f.tearing or f.wind or f.tethers or f.self_collision)
        # On the CPU a grid runs W particles an iteration (lanes); box colliders need the
        # swept test and stay on the scalar paths.
        self.lanes = self.make_lanes(physics, g)
        self.f = None if self.fused or self.lanes else g.vector(3, m.real, m.capacity)  # forces (N)
        # the second state buffer of `advance`; with lanes only a solver whose lanes were
        # switched off (tests compare the two) needs it
        self.x_b = self.v_b = None
        self.groups = []                # fields made after the cloth's (Cloth.close frees them)
        if self.fused and self.lanes is None:
            self.x_b, self.v_b = (g.vector(3, self.real, m.capacity) for _ in range(2))

    def second_buffer(self):
        if self.x_b is None:
            P = self.model.capacity
            (self.x_b, self.v_b), grp = group_of(
                lambda g: tuple(g.vector(3, self.real, P) for _ in range(2)))
            self.groups.append(grp)

    def path(self):
        """'lanes xW' ('serial' when a frame is one serial kernel), 'one pass' or 'step by step'."""
        if self.lanes is not None:
            return self.lanes_path()
        return "one pass" if self.fused else "step by step"

    # ---------------------------------------------------------------- stepping
    def step_frame(self, substeps, tear, on_tear):
        """A whole frame on the lanes, returning their blow-up check (None where there are
        none: substep by substep). `tear`: a spring may break; on_tear(n) applies the tear
        model to n candidates (the lanes stop after the substep that found them, and go on
        from the next)."""
        if self.lanes is None:
            return None
        return self.lanes.step_frame(substeps, tear, on_tear)

    def substep(self, s, sweeps, tear):
        st = self.state
        if self.fused:
            self.second_buffer()
            if s % 2 == 0:
                self.advance(st.x, st.v, self.x_b, self.v_b)
            else:
                self.advance(self.x_b, self.v_b, st.x, st.v)
            return 0
        return self.force_substep(self.model.grid_stencil, sweeps, tear)

    def end_frame(self, substeps):
        if self.fused and substeps % 2:       # the last substep wrote the second buffer
            self.copy_state(self.x_b, self.v_b, self.state.x, self.state.v)

    # ---------------------------------------------------------------- kernels
    @ti.kernel
    def force_substep(self, stencil: ti.template(), sweeps: ti.template(),
                      tear: ti.template()) -> ti.i32:
        """One substep, each physical step a pass of its own, in order: forces, integration,
        then the shared constraint passes (returns the tear candidates). One launch instead
        of six: on the CPU the launches cost more than a small cloth's work."""
        self.accumulate_forces_pass(stencil)
        self.integrate_pass()
        return self.physics.constraint_passes(sweeps, tear)

    @ti.func
    def accumulate_forces_pass(self, stencil: ti.template()):
        """Forces into f before any velocity changes (see Physics.force_on)."""
        m, st, ph = self.model, self.state, self.physics
        ti.loop_config(serialize=m.loops.heavy)
        for p in range(m.live_particles[None]):
            if self.hand.moves_freely(m.w, p):
                self.f[p] = ph.force_on(p, st.x, st.v, stencil)

    @ti.func
    def integrate_pass(self):
        """x, v from the forces in f (see integrate_particle)."""
        m, st = self.model, self.state
        h = self.params.dt[None]
        explicit = self.params.explicit[None] == 1
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            xp, vp = self.integrate_particle(p, st.x[p], st.v[p], self.f[p], h, explicit)
            st.x[p], st.v[p] = xp, vp
            if ti.static(self.features.strain_limit):
                self.physics.x_pre[p] = xp

    @ti.func
    def integrate_particle(self, p, xp, vp, fp, h, explicit):
        """Explicit Euler (seed eq. 7: x advances with the old v) or symplectic Euler (v first,
        x with the new v). Held particles move with the hand (kinematic)."""
        m, hand = self.model, self.hand
        xo, vo = xp, vp
        if hand.moves_freely(m.w, p):
            xo, vo = euler_update(xp, vp, fp, m.w[p], h, explicit)
            for b in ti.static(range(self.features.boxes)):   # no tunnelling through thin boxes
                xo, vo = sweep_box(xp, xo, vo, m.box_lo[b], m.box_hi[b])
        elif hand.held[p]:
            xo, vo = hand.follow(p, xp, h)
        return xo, vo

    @ti.kernel
    def advance(self, xs: ti.template(), vs: ti.template(), xd: ti.template(), vd: ti.template()):
        """A whole substep in one pass for scenes without constraints between particles
        (no strain limit, no tearing, no wind): forces, integration and collisions read the
        state from (xs, vs) and write the next one to (xd, vd), so nothing is read after it
        changed and thread order does not matter."""
        m, ph = self.model, self.physics
        h = self.params.dt[None]
        explicit = self.params.explicit[None] == 1
        mu = self.params.friction[None]
        ti.loop_config(serialize=m.loops.heavy)
        for p in range(m.live_particles[None]):
            xp, vp = xs[p], vs[p]
            fp = ti.zero(xp)
            free = self.hand.moves_freely(m.w, p)
            if free:
                fp = ph.force_on(p, xs, vs, self.stencil)
            xp, vp = self.integrate_particle(p, xp, vp, fp, h, explicit)
            if free:
                xp, vp = ph.collide_particle(xp, vp, mu)
            xd[p], vd[p] = xp, vp

    @ti.kernel
    def copy_state(self, xs: ti.template(), vs: ti.template(), xd: ti.template(), vd: ti.template()):
        ti.loop_config(serialize=self.model.loops.light)
        for p in range(self.model.live_particles[None]):
            xd[p], vd[p] = xs[p], vs[p]
