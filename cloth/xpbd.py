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
"""
import taichi as ti


@ti.data_oriented
class XPBD:
    def __init__(self, cloth):
        self.c = cloth
        self.lam = ti.field(cloth.real, max(1, cloth.spring_capacity))   # lambda (N s^2)
        self.x0 = ti.Vector.field(3, cloth.real, cloth.capacity)         # x at the step's start
        # the constraints' corrections, kept apart: v = v_predicted + dx / h instead of
        # (x - x0) / h, which in float32 loses the motion to round-off at small steps
        self.dx = ti.Vector.field(3, cloth.real, cloth.capacity)

    @ti.kernel
    def predict(self):
        """v += h w F_ext, x += h v (held particles move with the hand); lambda = 0."""
        c = self.c
        h = c.dt[None]
        ti.loop_config(serialize=c.serial_light)
        for p in range(c.live_particles[None]):
            xp, vp = c.x[p], c.v[p]
            self.x0[p] = xp
            self.dx[p] = ti.zero(xp)
            if c.w[p] > 0:
                vp += h * c.w[p] * c.external_force(p, vp)
                c.v[p], c.x[p] = vp, xp + h * vp
            elif c.held[p]:
                c.x[p] = c.grab_goal[None] + c.hold_offset[p]
        ti.loop_config(serialize=c.serial_light)
        for s in range(c.live_springs[None]):
            self.lam[s] = 0.0

    @ti.func
    def solve_spring(self, s, h):
        c = self.c
        a, b = c.spring_a[s], c.spring_b[s]
        wa, wb = c.w[a], c.w[b]
        L = c.spring_L[s]
        k = c.k_family[None][c.spring_family[s]] / ti.max(L, 1e-12)
        x12 = c.x[a] - c.x[b]
        l = x12.norm()
        if l > 1e-12 and k > 0 and wa + wb > 0:
            alpha = 1.0 / (k * h * h)               # alpha~ = compliance / h^2
            u = x12 / l
            # the damper kd as constraint damping (Macklin et al. 2016, eq. 26):
            # gamma = alpha beta / h with alpha = 1/k, beta = kd
            gamma = c.kd[None] / (k * h)
            rate = u.dot(h * (c.v[a] - c.v[b]) + self.dx[a] - self.dx[b])   # u . (x - x0)
            dl = (-(l - L) - alpha * self.lam[s] - gamma * rate) / ((1.0 + gamma) * (wa + wb) + alpha)
            c.x[a] += wa * dl * u
            c.x[b] -= wb * dl * u
            self.dx[a] += wa * dl * u
            self.dx[b] -= wb * dl * u
            self.lam[s] += dl

    @ti.kernel
    def solve(self):
        """One Gauss-Seidel sweep over every spring, colour by colour; springs made by tearing
        belong to no colour and follow in one serial pass."""
        c = self.c
        h = c.dt[None]
        for col in ti.static(range(len(c.all_colours))):
            ti.loop_config(serialize=c.serial_colours)
            for s in range(c.colour_begin[col], c.colour_end[col]):
                if c.spring_alive[s]:
                    self.solve_spring(s, h)
        if ti.static(c.features.tearing):
            ti.loop_config(serialize=True)
            for s in range(c.spring_count, c.live_springs[None]):
                if c.spring_alive[s]:
                    self.solve_spring(s, h)

    @ti.kernel
    def velocities(self):
        """v = (x - x_0) / h: the predicted velocity plus the corrections over h for free
        particles; held ones moved with the hand."""
        c = self.c
        h = c.dt[None]
        ti.loop_config(serialize=c.serial_light)
        for p in range(c.live_particles[None]):
            if c.w[p] > 0:
                c.v[p] += self.dx[p] / h
            elif c.held[p]:
                c.v[p] = (c.x[p] - self.x0[p]) / h

    @ti.kernel
    def find_overloaded(self, tear_force: ti.f64) -> ti.i32:
        """Add to the tear candidates (after find_overstrained) the structural and shear springs
        whose constraint force |lambda| / h^2 exceeds tear_force and that are not there yet;
        their key is the force's multiple of the threshold, so the worst break first."""
        c = self.c
        h = c.dt[None]
        eps = c.tear_strain[None]
        ti.loop_config(serialize=c.serial_light)
        for s in range(c.live_springs[None]):
            if c.spring_alive[s] and c.spring_family[s] != 2:
                L = c.spring_L[s]
                e = (c.x[c.spring_a[s]] - c.x[c.spring_b[s]]).norm() / L - 1.0
                over = ti.abs(self.lam[s]) / (h * h) / ti.cast(tear_force, c.real)
                if over > 1 and not (eps > 0 and e > eps):
                    k = ti.atomic_add(c.n_cand[None], 1)
                    if k < c.candidate_capacity:
                        c.cand[k], c.cand_strain[k] = s, over
        return ti.min(c.n_cand[None], c.candidate_capacity)

    def step(self, iterations):
        self.predict()
        for _ in range(iterations):
            self.solve()
        self.velocities()
