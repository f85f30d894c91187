"""BDF2, the second-order backward differentiation formula (Choi and Ko 2002; named by the seed
as a semi-implicit scheme without Baraff-Witkin's artificial damping):

    x_{n+1} - 4/3 x_n + 1/3 x_{n-1} = 2/3 h v_{n+1}
    v_{n+1} - 4/3 v_n + 1/3 v_{n-1} = 2/3 h M^-1 F(x_{n+1}, v_{n+1})

Linearised like backward Euler (F(n+1) = F_n + dF/dx (x_{n+1} - x_n) + dF/dv dv), it is the same
linear system with the step h replaced by a = 2h/3:

    (M - a dF/dv - a^2 dF/dx) dv = M (v_n - v_{n-1}) / 3 + a (F_n + dF/dx y),
    y = (x_n - x_{n-1}) / 3 + a v_n,
    v_{n+1} = v_n + dv,   x_{n+1} = x_n + (x_n - x_{n-1}) / 3 + a v_{n+1},

so it reuses implicit Euler's matrix-free CG (same spring Jacobians, filter and preconditioner).
One difference: the matrix keeps the clamped geometric stiffness (positive definite), but the
force's linearisation on the right (dF/dx y) uses the exact one, g = 1 - L / l even for a
compressed spring. With the clamped one there too, the force at n+1 would be off by
O(h) wherever a spring is compressed, and the scheme first order on a cloth. At steps too
long to resolve a compressed spring (a^2 |k g| / m > 1) its exact transverse term is faded
towards the clamp, k g / (1 + a^2 |k g| / m), while the stiffness along the spring stays k:
without that, one step a frame (h = 1/60) makes the matrix and
the right side disagree enough to blow up, while at resolved steps the change is O(h^4).
It keeps the previous step (x_{n-1}, v_{n-1}) as state: registered with the State, so a split
particle inherits its parent's history. The first step after a start, a reset or a change of
dt has no history and is a backward Euler step. Drag's velocity Jacobian is in the matrix
too (wind stays explicit: first order in the wind's term). Second order and A-stable: on a linear
oscillator it damps far less than backward Euler, though it still damps the highest
frequencies a little (its amplification factor stays below 1).
"""
import taichi as ti

from .implicit_euler import ImplicitEuler


@ti.data_oriented
class BDF2(ImplicitEuler):
    IMPLICIT_DRAG = True       # explicit drag would make the scheme first order again

    def __init__(self, physics, g):
        super().__init__(physics, g)
        P, real = self.model.capacity, self.model.real
        self.x_prev = self.state.keep_per_particle(g.vector(3, real, P))   # x_{n-1} (m)
        self.v_prev = self.state.keep_per_particle(g.vector(3, real, P))   # v_{n-1} (m/s)
        self.started = g.field(ti.i32, ())        # 1 once a previous step exists

    def restart(self):
        self.started[None] = 0

    def ready(self):
        self.restart()

    @ti.func
    def step_scale(self):
        h = self.params.dt[None]
        return ti.select(self.started[None] == 1, h * 2.0 / 3.0, h)    # 2/3 as an f32 literal would round

    @ti.func
    def displacement(self, p, h, a, bdf):
        """The part of x_{n+1} - x_n known before the solve: (x_n - x_{n-1}) / 3 + a v_n (BDF2),
        h v_n (backward Euler, and a held particle, whose v is the hand's)."""
        st = self.state
        y = h * st.v[p]
        if bdf and not self.hand.held[p]:
            y = (st.x[p] - self.x_prev[p]) / 3.0 + a * st.v[p]
        return y

    @ti.func
    def drag_diagonal(self, p):
        """The diagonal of drag_block, for the Jacobi preconditioner."""
        v = self.state.v[p]
        s = self.model.m[p] * self.params.drag[None] * self.step_scale()
        out = ti.Vector([s, s, s])
        if ti.static(self.physics.features.quadratic_drag):
            speed = v.norm()
            out = s * speed + ti.zero(v)
            if speed > 1e-12:
                out += s * v * v / speed
        return out

    @ti.func
    def exact_stiffness(self, p, q, e):
        """(k1, k2) of dF/dx = -(k1 u u^T + k2 I) without the clamp: g = 1 - L / l."""
        m = self.model
        x = ti.static(self.state.x)
        s = e >> 1
        L = m.spring_L[s]
        k, kd = self.physics.spring_k_kd(s)
        x12 = x[p] - x[q]
        l = x12.norm()
        g = l * 0.0
        u = ti.zero(x12)
        if l > 1e-12:
            g = 1.0 - L / l
            u = x12 / l
        k *= self.acts(p, q, s, k, kd, l, u)      # where the force acts, as the matrix
        return k * (1.0 - g), k * g

    @ti.func
    def prepare_pass(self):
        """Held particles take the hand's velocity; b = M (v_n - v_{n-1}) / 3 + a (F + dF/dx y),
        the Jacobi diagonal, dv = 0, r = b (filtered), z = r / diag, d = z. Returns r . z."""
        m, st, hand = self.model, self.state, self.hand
        h = self.params.dt[None]
        bdf = self.started[None] == 1
        a = self.step_scale()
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
                r = a * self.physics.force_on(p, st.x, st.v, None)
                if bdf:
                    r += m.m[p] * (st.v[p] - self.v_prev[p]) / 3.0
                yp = self.displacement(p, h, a, bdf)
                for k in range(m.max_springs):
                    e = m.adj[p, k]
                    if e < 0:
                        break
                    q, u, c1, c2, k1, k2 = self.spring_terms(p, e)
                    j1, j2 = self.exact_stiffness(p, q, e)
                    if j2 < 0.0:        # compressed: the transverse term fades once a^2 |k g| / m > 1
                        j2f = j2 / (1.0 + a * a * ti.abs(j2) / m.m[p])
                        j1, j2 = j1 + j2 - j2f, j2f             # along u it stays k
                    dy = yp - self.displacement(q, h, a, bdf)
                    r -= a * (j1 * u.dot(dy) * u + j2 * dy)
                    dg += c1 * u * u + c2
                if ti.static(self.physics.features.drag):
                    dg += self.drag_diagonal(p)
            self.start_row(p, r, dg)
        return self.reduce_rz()

    @ti.func
    def finish_pass(self):
        """v_{n+1} = v_n + dv, x_{n+1} from the BDF2 (or first backward Euler) formula; held
        particles land on the hand; the step's start becomes the history."""
        m, st, hand = self.model, self.state, self.hand
        h = self.params.dt[None]
        bdf = self.started[None] == 1
        a = self.step_scale()
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            xn, vn = st.x[p], st.v[p]
            xo, vo = xn, vn
            if hand.moves_freely(m.w, p):
                vo = vn + self.dv[p]
                xo = xn + h * vo
                if bdf:
                    xo = xn + (xn - self.x_prev[p]) / 3.0 + a * vo
            elif hand.held[p]:
                xo = xn + h * vn
            self.x_prev[p], self.v_prev[p] = xn, vn
            st.x[p], st.v[p] = xo, vo
            if ti.static(self.physics.features.strain_limit):
                self.physics.x_pre[p] = xo
        self.started[None] = 1
