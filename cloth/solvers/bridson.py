"""Bridson, Marino and Fedkiw 2003 ("Simulation of clothing with folds and wrinkles", SCA 2003,
its mixed explicit/implicit time integration), the scheme the seed's conclusion asks for: the
elastic forces explicit, the damping forces implicit, each second order: central differences
(Newmark with beta = 0, gamma = 1/2) for the elastic forces, the trapezoidal rule for the
damping. As PhysBAM's NEWMARK_EVOLUTION (the same group's code: Advance_One_Time_Step_Position,
then _Velocity with use_trapezoidal_rule_for_velocities) runs it, a substep is two linear
solves in the damping Jacobian D = dF/dv:

    (M - h/2 D(x_n)) (v' - v_n) = h/2 F(x_n, v_n)        v' = v_{n+1/2}: backward Euler to t + h/2
    x_{n+1} = x_n + h v'                                  then Provot's limit, tethers, contacts
    (M - h/2 D(xm)) (v_{n+1} - v_n) = h F(xm, v_n)       xm = (x_n + x_{n+1}) / 2: trapezoidal

The second is v_{n+1} = v_n + h M^-1 (F_e(xm) + F_d(xm, (v_n + v_{n+1}) / 2)) with F linear in
v: the elastic force at the midpoint (explicit: x_{n+1} is known) and the damping averaged over
the step. F is the whole force (seed eqs. 3-4: gravity, drag, wind, springs and dampers); D
holds the springs' dampers (-kd u u^T) and drag's Jacobian at v_n, so quadratic drag is
linearised at v_n (second order); wind stays explicit (its normals are the cloth's, first order
in the wind's term, as in BDF2). PhysBAM filters v' (its strain limit on velocities) and adds
collision impulses to v_n before the position update; here Provot's limit and the contacts are
position projections (Mueller et al. 2007), so they act on x_{n+1} and v' after it (Provot's
position pass, then its velocity correction on v'), and what they changed in v' is added to
v_{n+1}, so a contact or the limit keeps its effect on the velocity. (PhysBAM's second solve is
a backward Euler half step from v_n at xm, v_{n+1} = 2 v* - v_n: the same equation.)

Stable while h < (g + sqrt(g^2 + 4 w^2)) / w^2 for a mode x'' = -w^2 x - g x': never below the
undamped 2 / w, and damping raises it (symplectic Euler's limit falls with g), so strong damping
no longer sets the step. Second order in h (tests/test_bridson.py). Each solve is implicit
Euler's matrix-free CG (filter, Jacobi preconditioner, tolerance cg_tol) on M - h/2 D.
"""
import taichi as ti

from .implicit_euler import ImplicitEuler


@ti.data_oriented
class Bridson(ImplicitEuler):
    IMPLICIT_DRAG = True

    def __init__(self, physics, g):
        super().__init__(physics, g)
        P, real = self.model.capacity, self.model.real
        self.x_n, self.v_n, self.x_next, self.v_half, self.dv_c = (
            g.vector(3, real, P) for _ in range(5))
        # each listed spring's damping block as w w^T (w = sqrt(h/2 kd) u) and its far end,
        # made once a solve: CG's products then read them instead of working them out again
        S = self.model.max_springs
        self.guess = g.vector(3, real, P)     # the last solve's dv: the next one starts from it
        self.block_w = g.vector(3, real, (P, S))
        self.block_q = g.field(ti.i32, (P, S))

    def restart(self):
        """No start for CG from before a reset or a new step (or a blow-up's NaN)."""
        super().restart()
        self.guess.fill(0)

    @ti.func
    def step_scale(self):
        """h/2: both solves' matrix is M - h/2 D (drag_block reads it)."""
        return self.params.dt[None] * 0.5

    @ti.func
    def spring_terms(self, p, e):
        """The damping block of spring e at p: h/2 kd u u^T (no stiffness: elastic forces are
        explicit), in implicit Euler's form (c2 = k1 = k2 = 0), where the spring acts (a
        push-only one: `acts`; the trapezoidal rule does not damp a stiff mode, it reverses
        it, so a damper left explicit flips sign from one step to the next)."""
        m, st = self.model, self.state
        s = e >> 1
        q = m.spring_b[s] if (e & 1) == 0 else m.spring_a[s]
        k, kd = self.physics.spring_k_kd(s)
        x12 = st.x[p] - st.x[q]
        l = x12.norm()
        u = ti.zero(x12)
        if l > 1e-12:
            u = x12 / l
        zero = 0.0 * l
        return q, u, self.acts(p, q, s, k, kd, l, u) * self.step_scale() * kd, zero, zero, zero

    @ti.func
    def damping_pass(self, scale):
        """b = scale h F(x, v) (scale 1/2, then 1), the Jacobi diagonal of M - h/2 D (springs),
        dv = 0, r = b (filtered), z = r / diag, d = z; returns r . z. x, v hold the point the
        forces are evaluated at (x_n, v_n; then xm, v_n)."""
        m, st = self.model, self.state
        c = self.params.dt[None] * scale
        ti.loop_config(serialize=m.loops.heavy)
        for p in range(m.live_particles[None]):
            self.dv[p] = ti.zero(self.dv[p])
            r = ti.zero(self.dv[p])
            dg = ti.Vector([1.0, 1.0, 1.0], self.real) * m.m[p]
            if self.hand.moves_freely(m.w, p):
                r = c * self.physics.force_on(p, st.x, st.v, None)
                for k in range(m.max_springs):
                    e = m.adj[p, k]
                    if e < 0:
                        break
                    q, u, c1, c2, k1, k2 = self.spring_terms(p, e)
                    dg += c1 * u * u
                    self.block_w[p, k], self.block_q[p, k] = ti.sqrt(c1) * u, q
            self.start_row(p, r, dg)
        return self.reduce_rz()

    @ti.func
    def warm_start(self, scale):
        """Start CG from dv = scale * guess (the velocity change varies slowly: the first solve
        of a substep starts from half the last substep's, the second from twice the first's):
        r = b - A dv. Returns (r . z, b . diag^-1 b), the second the reference the tolerance is
        measured against, so a good start saves iterations."""
        m = self.model
        rzb = self.reduce_rz()
        s = scale if rzb > 0 else 0.0                 # b = 0: dv = 0 (CG stops at once)
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):      # CG's rows only: a held row keeps dv = 0
            self.d[p] = ti.zero(self.d[p])
            if self.hand.moves_freely(m.w, p):
                self.d[p] = s * self.guess[p]
        self.apply_pass()
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            self.dv[p] = self.d[p]
            self.r[p] -= self.q[p]
            self.z[p] = self.r[p] / self.diag[p]
            self.d[p] = self.z[p]
        return self.reduce_rz(), rzb

    @ti.func
    def keep_guess(self):
        ti.loop_config(serialize=self.model.loops.light)
        for p in range(self.model.live_particles[None]):
            self.guess[p] = self.dv[p]

    @ti.func
    def spring_block(self, p, k, e, dp):
        """Spring e's part of (A d)_p from the block damping_pass stored: w (w . (d_p - d_q))."""
        w = self.block_w[p, k]
        return w.dot(dp - self.d[self.block_q[p, k]]) * w

    @ti.kernel
    def bridson_substep(self, sweeps: ti.template(), tear: ti.template(), tol: ti.f64,
                        max_iter: ti.i32) -> ti.i32:
        """A whole substep in one launch, its two CG solves inside (as implicit Euler's
        solve_step): the half step and the position update, the constraint passes (their tear
        candidates returned), the trapezoidal velocity update."""
        m, st, hand = self.model, self.state, self.hand
        h = self.params.dt[None]
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):     # x_n, v_n; held particles: the hand's v
            if hand.held[p]:
                st.v[p] = hand.velocity(p, st.x, h)
            self.x_n[p], self.v_n[p] = st.x[p], st.v[p]
        self.damping_pass(0.5)
        rz, rzb = self.warm_start(0.5)
        it, rz = self.cg_iterate(rz, rzb, tol, max_iter)
        self.keep_guess()
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):     # v' = v_n + dv, x_{n+1} = x_n + h v'
            if hand.moves_freely(m.w, p) or hand.held[p]:
                st.v[p] += self.dv[p]
                st.x[p] += h * st.v[p]
            self.v_half[p] = st.v[p]
            if ti.static(self.physics.features.strain_limit):
                self.physics.x_pre[p] = st.x[p]
        found = self.physics.constraint_passes(sweeps, tear)
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):     # the constraints' change of v'; x, v to xm, v_n
            self.dv_c[p] = st.v[p] - self.v_half[p]
            self.v_half[p] = st.v[p]
            self.x_next[p] = st.x[p]
            st.x[p] = 0.5 * (self.x_n[p] + st.x[p])
            st.v[p] = self.v_n[p]
        self.damping_pass(1.0)
        rz, rzb = self.warm_start(2.0)
        it2, rz2 = self.cg_iterate(rz, rzb, tol, max_iter)
        self.keep_guess()
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):     # v_{n+1}; held and pinned keep v'
            vo = self.v_half[p]
            if hand.moves_freely(m.w, p):
                vo = self.v_n[p] + self.dv[p] + self.dv_c[p]
            st.x[p], st.v[p] = self.x_next[p], vo
        self.cg_its[None] = it + it2
        self.cg_rel[None] = ti.sqrt(rz2 / rzb) if rzb > 0 else 0.0
        return found

    def substep(self, s, sweeps, tear):
        sc = self.params.scene
        return self.bridson_substep(sweeps, tear, sc.cg_tol, sc.cg_iters)
