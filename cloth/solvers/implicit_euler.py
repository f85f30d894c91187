"""Implicit (backward) Euler, linearised as in Baraff and Witkin 1998 (the seed's eq. 10):

    (M - h dF/dv - h^2 dF/dx) dv = h (F + h dF/dx v),    v += dv,  x += h v,

solved matrix-free by conjugate gradient with a Jacobi preconditioner, in Taichi kernels (every
backend). Pinned and held particles are constraints of Baraff-Witkin's filtered CG: their rows
of the residual and the search direction are zero, so their dv stays at what the hand (or the
pin) prescribes. Springs are read from the cloth's per-particle lists each solve, so nothing is
cached across steps and a tear (new springs, split particles) needs no rebuild here.

Spring Jacobians (x12 = x1 - x2, l = |x12|, u = x12 / l, k = ks / L):
    dF1/dx1 = -k (u u^T + g (I - u u^T)),  g = max(0, 1 - L / l)
    dF1/dv1 = -kd u u^T
The exact geometric term has g = 1 - L / l, negative for a compressed spring, which makes the
matrix indefinite (CG then diverges, Choi and Ko 2002); clamping it at 0 keeps
A = M - h dF/dv - h^2 dF/dx symmetric positive definite. Drag and wind are taken explicitly
(in F only): they are soft and need no implicit treatment.
"""
import taichi as ti

from ..physics import damper_pull, hooke_pull, push_only
from .base import Solver

BLOCK = 256        # particles per partial sum: reductions in a fixed order, so runs are identical


@ti.data_oriented
class ImplicitEuler(Solver):
    IMPLICIT_DRAG = False      # drag's velocity Jacobian in the matrix (BDF2: for its order)

    def __init__(self, physics, g):
        self.physics = physics
        self.model, self.state, self.params, self.hand = (physics.model, physics.state,
                                                          physics.params, physics.hand)
        P, real = self.model.capacity, self.model.real
        self.real = real
        self.dv = g.vector(3, real, P)       # the unknown
        self.r = g.vector(3, real, P)        # residual
        self.z = g.vector(3, real, P)        # preconditioned residual
        self.d = g.vector(3, real, P)        # search direction
        self.q = g.vector(3, real, P)        # A d
        self.diag = g.vector(3, real, P)     # Jacobi preconditioner: diagonal of A
        self.nblocks = max(1, -(-P // BLOCK))
        self.partial = g.field(real, self.nblocks)
        self.cg_its = g.field(ti.i32, ())             # iterations of the last solve
        self.cg_rel = g.field(ti.f64, ())             # its relative preconditioned residual

    # ---- one spring's blocks
    @ti.func
    def spring_terms(self, p, e):
        """Neighbour q, direction u, and the coefficients of spring e (an adjacency code) at p:
        h^2 dF/dx + h dF/dv = -(c1 u u^T + c2 I) and dF/dx = -(k1 u u^T + k2 I)."""
        m = self.model
        x = ti.static(self.state.x)
        s = e >> 1
        q = m.spring_b[s] if (e & 1) == 0 else m.spring_a[s]
        L = m.spring_L[s]
        k, kd = self.physics.spring_k_kd(s)
        x12 = x[p] - x[q]
        l = x12.norm()
        u = ti.zero(x12)
        g = l * 0.0                            # typed like the cloth's reals
        if l > 1e-12:
            u = x12 / l
            g = ti.max(0.0, 1.0 - L / l)       # clamped geometric stiffness (see above)
        on = self.acts(p, q, s, k, kd, l, u)
        h = self.step_scale()
        k1, k2 = on * k * (1.0 - g), on * k * g
        return q, u, on * h * kd + h * h * k1, h * h * k2, k1, k2

    @ti.func
    def acts(self, p, q, s, k, kd, l, u):
        """1 where spring s's force acts at (x, v), else 0: a push-only spring is in the matrix
        exactly where its force is on (physics.spring_coefficient: while the whole pull, damper
        included, pushes); a damper in the force but not in the matrix is explicit, and past
        h kd / m = 2 it blows up."""
        m = self.model
        rate = (self.state.v[p] - self.state.v[q]).dot(u)     # v12 . u: inv = 1 below
        pull = hooke_pull(k, l, m.spring_L[s]) + damper_pull(kd, rate, 1.0)
        return 1.0 - push_only(m.spring_family[s], self.physics.features.membrane) * ti.select(pull > 0.0, 1.0, 0.0)

    @ti.func
    def drag_block(self, p, d):
        """-a dF_drag/dv d: drag's Jacobian (seed eq. 3), m dc (|v| d + (v . d) v / |v|) for
        the quadratic model, m dc d for the linear one, times the step scale a."""
        v = self.state.v[p]
        s = self.model.m[p] * self.params.drag[None] * self.step_scale()
        out = s * d
        if ti.static(self.physics.features.quadratic_drag):
            speed = v.norm()
            out = s * speed * d
            if speed > 1e-12:
                out += s * v.dot(d) / speed * v
        return out

    @ti.func
    def step_scale(self):
        """The a of the matrix M - a dF/dv - a^2 dF/dx: the step h for backward Euler."""
        return self.params.dt[None]

    # ---- kernels, one per stage of the solve
    @ti.func
    def prepare_pass(self):
        """Held particles take the hand's velocity; the right-hand side
        b = h (F + h dF/dx v), the Jacobi diagonal, dv = 0, r = b (filtered), z = r / diag,
        d = z. Returns r . z."""
        m, st, hand = self.model, self.state, self.hand
        h = self.params.dt[None]
        ti.loop_config(serialize=m.loops.heavy)
        for p in range(m.live_particles[None]):
            if hand.held[p]:
                st.v[p] = hand.velocity(p, st.x, h)
        ti.loop_config(serialize=m.loops.heavy)
        for p in range(m.live_particles[None]):
            self.dv[p] = ti.zero(self.dv[p])
            r = ti.zero(self.dv[p])
            dg = ti.Vector([1.0, 1.0, 1.0], self.real) * m.m[p]
            if hand.moves_freely(m.w, p):
                r = h * self.physics.force_on(p, st.x, st.v, None)   # lists: the Jacobians read them too
                for k in range(m.max_springs):
                    e = m.adj[p, k]
                    if e < 0:
                        break
                    q, u, c1, c2, k1, k2 = self.spring_terms(p, e)
                    dvel = st.v[p] - st.v[q]
                    r -= h * h * (k1 * u.dot(dvel) * u + k2 * dvel)
                    dg += c1 * u * u + c2
            self.start_row(p, r, dg)
        return self.reduce_rz()

    @ti.func
    def start_row(self, p, r, dg):
        """CG's start at row p from dv = 0: r = b (the prepare passes' right side), the Jacobi
        diagonal, z = r / diag, d = z."""
        self.r[p] = r
        self.diag[p] = dg
        self.z[p] = r / dg
        self.d[p] = self.z[p]

    @ti.func
    def reduce_rz(self):
        m = self.model
        ti.loop_config(serialize=m.loops.heavy)
        for b in range(self.nblocks):
            acc = ti.cast(0.0, self.real)
            for p in range(b * BLOCK, ti.min((b + 1) * BLOCK, m.live_particles[None])):
                acc += self.r[p].dot(self.z[p])
            self.partial[b] = acc
        return self.sum_partials()

    @ti.func
    def sum_partials(self):
        total = ti.cast(0.0, ti.f64)
        ti.loop_config(serialize=True)
        for b in range(self.nblocks):
            total += ti.cast(self.partial[b], ti.f64)
        return total

    @ti.func
    def apply_pass(self):
        """q = A d with A = M + sum over springs of (c1 u u^T + c2 I) (d_p - d_q), filtered
        (constrained rows are zero); returns d . q."""
        m = self.model
        ti.loop_config(serialize=m.loops.heavy)
        for b in range(self.nblocks):
            acc = ti.cast(0.0, self.real)
            for p in range(b * BLOCK, ti.min((b + 1) * BLOCK, m.live_particles[None])):
                out = ti.zero(self.d[p])
                if self.hand.moves_freely(m.w, p):
                    dp = self.d[p]
                    out = m.m[p] * dp
                    for k in range(m.max_springs):
                        e = m.adj[p, k]
                        if e < 0:
                            break
                        out += self.spring_block(p, k, e, dp)
                    if ti.static(self.IMPLICIT_DRAG and self.physics.features.drag):
                        out += self.drag_block(p, dp)
                self.q[p] = out
                acc += self.d[p].dot(out)
            self.partial[b] = acc
        return self.sum_partials()

    @ti.func
    def update_pass(self, alpha):
        """dv += alpha d, r -= alpha q, z = r / diag; returns r . z."""
        m = self.model
        a = ti.cast(alpha, self.real)
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            self.dv[p] += a * self.d[p]
            self.r[p] -= a * self.q[p]
            self.z[p] = self.r[p] / self.diag[p]
        return self.reduce_rz()

    @ti.func
    def direction_pass(self, beta):
        """d = z + beta d."""
        m = self.model
        b = ti.cast(beta, self.real)
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            self.d[p] = self.z[p] + b * self.d[p]

    @ti.func
    def finish_pass(self):
        """v += dv, x += h v (held particles land on the hand); x before constraints is kept
        for Provot's velocity correction."""
        m, st = self.model, self.state
        h = self.params.dt[None]
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            if self.hand.moves_freely(m.w, p) or self.hand.held[p]:
                st.v[p] += self.dv[p]
                st.x[p] += h * st.v[p]
            if ti.static(self.physics.features.strain_limit):
                self.physics.x_pre[p] = st.x[p]

    @ti.func
    def spring_block(self, p, k, e, dp):
        """Spring e's (the k-th of p's) part of (A d)_p: (c1 u u^T + c2 I) (d_p - d_q)."""
        q, u, c1, c2, k1, k2 = self.spring_terms(p, e)
        dd = dp - self.d[q]
        return c1 * u.dot(dd) * u + c2 * dd

    @ti.func
    def cg_pass(self, rz0, tol, max_iter):
        """solve()'s iterations inside a kernel (one launch for the whole solve; the loops over
        particles then run serially): (iterations, r . z) from r . z = rz0 after prepare."""
        return self.cg_iterate(rz0, rz0, tol, max_iter)

    @ti.func
    def cg_iterate(self, rz_start, rz0, tol, max_iter):
        """CG's iterations from r . z = rz_start until r . z <= tol^2 rz0 (rz0: the r . z of
        the right side, which a warm start's first residual is measured against)."""
        rz = rz_start
        k = 0
        ti.loop_config(serialize=True)
        for _ in range(max_iter):
            if rz <= tol * tol * rz0 or rz0 <= 0:
                break
            dq = self.apply_pass()
            if dq <= 0:          # A is positive definite: only round-off gets here
                break
            rz_new = self.update_pass(rz / dq)
            self.direction_pass(rz_new / rz)
            rz = rz_new
            k += 1
        return k, rz

    # ---- the solve
    def substep(self, s, sweeps, tear):
        sc = self.params.scene
        self.solve(sc.cg_tol, sc.cg_iters)              # writes x_pre
        return self.physics.after_integration(False, sweeps, tear)

    def solve(self, tol, max_iter):
        """One implicit step; CG stops when the preconditioned residual has fallen by
        `tol` (relative, r.z / r0.z0 < tol^2) or after max_iter iterations. Where the heavy
        loops run serially anyway (a small cloth on the CPU) the whole solve is one launch;
        a larger cloth, or a GPU, keeps each pass a parallel loop, with the iteration driven
        from here (a loop inside a kernel runs its inner loops serially)."""
        if self.model.loops.heavy:
            self.solve_step(tol, max_iter)
            return
        rz = rz0 = self.prepare()
        k = 0
        while k < max_iter and rz > tol * tol * rz0 and rz0 > 0:
            dq = self.apply()
            if dq <= 0:          # A is positive definite: only round-off gets here
                break
            rz_new = self.update(rz / dq)
            self.direction(rz_new / rz)
            rz = rz_new
            k += 1
        self.cg_its[None] = k
        self.cg_rel[None] = (rz / rz0) ** 0.5 if rz0 > 0 else 0.0
        self.finish()

    @ti.kernel
    def prepare(self) -> ti.f64:
        return self.prepare_pass()

    @ti.kernel
    def apply(self) -> ti.f64:
        return self.apply_pass()

    @ti.kernel
    def update(self, alpha: ti.f64) -> ti.f64:
        return self.update_pass(alpha)

    @ti.kernel
    def direction(self, beta: ti.f64):
        self.direction_pass(beta)

    @ti.kernel
    def finish(self):
        self.finish_pass()

    @ti.kernel
    def solve_step(self, tol: ti.f64, max_iter: ti.i32):
        """The whole solve in one launch (a host loop costs a launch or three a CG iteration):
        the right side, CG (its loops inside then run serially), v and x."""
        rz0 = self.prepare_pass()
        k, rz = self.cg_pass(rz0, tol, max_iter)
        self.cg_its[None] = k
        self.cg_rel[None] = ti.sqrt(rz / rz0) if rz0 > 0 else 0.0
        self.finish_pass()

    @property
    def iterations(self):
        """CG iterations of the last solve (Bridson: of the last substep's two), for the panel."""
        return int(self.cg_its[None])

    @property
    def residual(self):
        """The last solve's relative preconditioned residual, for the panel."""
        return float(self.cg_rel[None])
