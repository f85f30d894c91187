"""XPBD (Macklin, Mueller and Chentanez 2016): every spring is a distance constraint
C = |x12| - L with compliance alpha = 1 / k (k = ks / L), solved on positions:

    alpha~ = alpha / h^2,  dlambda = (-C - alpha~ lambda) / (w1 + w2 + alpha~),
    x1 += w1 dlambda u,  x2 -= w2 dlambda u,  lambda += dlambda,

after a prediction with the external forces only (gravity, drag, wind); then v = (x - x_0) / h.
Following "small steps" (Macklin et al. 2019) the default is one iteration a substep, with
lambda reset each substep. Springs are visited colour by colour (no two springs of a colour
share a particle: parallel without races, Gauss-Seidel across colours); bend springs have
colours of their own. The spring dampers (kd) enter as XPBD's constraint damping (eq. 26 of the
paper), so the model is the same as the other integrators'. lambda / h^2 is the spring's
force (N), which tearing reads.

On the CPU a grid runs on the SIMD lanes (solvers/lanes.py, the same colours and order) unless
a spring may break on its constraint force (tear_force: lambda is kept on the step-by-step
path only) or boxes need the swept test; elsewhere substep by substep.
"""
import taichi as ti

from ..model import Family
from ..physics import push_only, xpbd_compliance, xpbd_dlambda
from .lanes import OnLanes


@ti.data_oriented
class XPBD(OnLanes):
    def __init__(self, physics, g):
        self.physics = physics
        m = self.model = physics.model
        self.state, self.params, self.hand = physics.state, physics.params, physics.hand
        self.lam = g.field(m.real, max(1, m.spring_capacity))   # lambda (N s^2)
        self.x0 = g.vector(3, m.real, m.capacity)         # x at the step's start
        # the constraints' corrections, kept apart: v = v_predicted + dx / h instead of
        # (x - x0) / h, which in float32 loses the motion to round-off at small steps
        self.dx = g.vector(3, m.real, m.capacity)
        self.lanes = self.make_lanes(physics, g, xpbd=True)

    def path(self):
        """'lanes xW' (as Euler.path) or 'step by step'."""
        if self.lanes is not None and self.params.scene.tear_force <= 0:
            return self.lanes_path()
        return "step by step"

    def step_frame(self, substeps, tear, on_tear):
        """A frame on the lanes, returning their blow-up check; None (substep by substep)
        without them or while springs break on their constraint force."""
        if self.lanes is None or self.params.scene.tear_force > 0:
            return None
        return self.lanes.step_frame(substeps, tear, on_tear)

    @ti.kernel
    def predict(self):
        """v += h w F_ext, x += h v (held particles move with the hand, at its velocity over
        the substep); lambda = 0."""
        m, st, hand = self.model, self.state, self.hand
        h = self.params.dt[None]
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            xp, vp = st.x[p], st.v[p]
            self.x0[p] = xp
            self.dx[p] = ti.zero(xp)
            if hand.moves_freely(m.w, p):
                vp += h * m.w[p] * self.physics.external_force(p, vp)
                st.v[p], st.x[p] = vp, xp + h * vp
            elif hand.held[p]:          # its velocity this substep: the dampers read it
                st.x[p], st.v[p] = hand.follow(p, xp, h)
        ti.loop_config(serialize=m.loops.light)
        for s in range(m.live_springs[None]):
            self.lam[s] = 0.0

    @ti.func
    def solve_spring(self, s, h):
        m = self.model
        x, v = ti.static(self.state.x, self.state.v)
        a, b = m.spring_a[s], m.spring_b[s]
        wa, wb = self.hand.inv_mass(m.w, a), self.hand.inv_mass(m.w, b)
        L = m.spring_L[s]
        k, kd = self.physics.spring_k_kd(s)
        x12 = x[a] - x[b]
        l = x12.norm()
        if push_only(m.spring_family[s], self.physics.features.membrane) > 0 and l > L:
            k = 0.0 * k                            # a bend spring that only pushes: inactive
        if l > 1e-12 and k > 0 and wa + wb > 0:
            u = x12 / l
            rate = u.dot(h * (v[a] - v[b]) + self.dx[a] - self.dx[b])   # u . (x - x0)
            alpha, gamma = xpbd_compliance(k, kd, h)
            dl = xpbd_dlambda(l - L, self.lam[s], rate, alpha, gamma, wa + wb, 1.0)
            x[a] += wa * dl * u
            x[b] -= wb * dl * u
            self.dx[a] += wa * dl * u
            self.dx[b] -= wb * dl * u
            self.lam[s] += dl

    @ti.kernel
    def solve(self):
        """One Gauss-Seidel sweep over every spring, colour by colour; springs made by tearing
        belong to no colour and follow in one serial pass."""
        m = self.model
        h = self.params.dt[None]
        for col in ti.static(range(len(m.all_colours))):
            ti.loop_config(serialize=m.loops.colours)
            for s in range(m.colour_begin[col], m.colour_end[col]):
                if m.spring_alive[s]:
                    self.solve_spring(s, h)
        if ti.static(m.features.tearing):
            ti.loop_config(serialize=True)
            for s in range(m.spring_count, m.live_springs[None]):
                if m.spring_alive[s]:
                    self.solve_spring(s, h)

    @ti.kernel
    def velocities(self):
        """v = (x - x_0) / h: the predicted velocity plus the corrections over h for free
        particles; held ones moved with the hand."""
        m, st, hand = self.model, self.state, self.hand
        h = self.params.dt[None]
        ti.loop_config(serialize=m.loops.light)
        for p in range(m.live_particles[None]):
            if hand.moves_freely(m.w, p):
                st.v[p] += self.dx[p] / h
            elif hand.held[p]:
                st.v[p] = (st.x[p] - self.x0[p]) / h

    @ti.kernel
    def find_overloaded(self, tear_force: ti.f64) -> ti.i32:
        """Add to the tear candidates (after the strain check) the structural and shear springs
        whose constraint force |lambda| / h^2 exceeds tear_force and that are not there yet;
        their key is the force's multiple of the threshold, so the worst break first."""
        m, tm = self.model, self.physics.tears
        x = ti.static(self.state.x)
        h = self.params.dt[None]
        eps = self.params.tear_strain[None]
        ti.loop_config(serialize=m.loops.light)
        for s in range(m.live_springs[None]):
            if m.spring_alive[s] and m.spring_family[s] < Family.BEND:        # in-plane
                L = m.spring_L[s]
                e = (x[m.spring_a[s]] - x[m.spring_b[s]]).norm() / L - 1.0
                over = ti.abs(self.lam[s]) / (h * h) / ti.cast(tear_force, m.real)
                if over > 1 and not (eps > 0 and e > eps):
                    tm.add_candidate(s, over)
        return ti.min(tm.n_cand[None], tm.candidate_capacity)

    def substep(self, s, sweeps, tear):
        """Predict, sweep, velocities; then Provot (x kept first), collisions and the tear
        check; XPBD also tears on constraint force."""
        sc = self.params.scene
        self.predict()
        for _ in range(sc.xpbd_iters):
            self.solve()
        self.velocities()
        n = self.physics.after_integration(True, sweeps, tear)
        if tear and sc.tear_force > 0:
            n = self.find_overloaded(sc.tear_force)
        return n
