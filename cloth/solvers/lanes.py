"""The one-pass substep of an untearable grid, W particles at a time (SIMD lanes on the CPU).

Taichi's CPU backend compiles one particle per loop iteration and does not vectorise across
iterations, but it does turn arithmetic on a W-wide ti.Vector into W-wide SIMD instructions
(LLVM's SLP vectoriser). So here a loop iteration holds a whole "chunk": lane l of chunk
(ib, j) is grid particle (l*R + ib, j), R = ceil(n / W) rows per lane. With rows striped that
way, every spring of the grid stencil (di, dj) joins lane l of a chunk to lane l of chunk
(ib + di, j + dj): whole vectors, no shuffles. Only where ib + di leaves [0, R) does the
neighbour sit in the next lane; two ghost chunks above and below (the stencil reaches two rows)
hold those, shifted by one lane, copied in a pass after each substep. Lanes whose neighbour row
lies outside the grid, and columns past its edges, are masked (multiplied by 0), not branched
on, so the loop body stays one block that LLVM can vectorise.

State: component-wise (SoA) fields, each a W-vector per chunk, two buffers (ping-pong), so
each substep reads one and writes the other and thread order cannot matter (as in
Euler.advance, whose physics this is, lane by lane). Between frames the state lives in the
State's ordinary fields; a frame gathers it in and scatters it back (two light passes).
"""
import numpy as np
import taichi as ti

from ..physics import (drag_coefficient, euler_update, ground_contact, sphere_contact,
                       push_only, spring_coefficient, spring_stiffness)

GHOST = 2          # the stencil reaches two rows (bend springs)
X, Y, Z, VX, VY, VZ = range(6)


def lane_width(arch, real, n):
    """W = 16 float32 lanes (AVX-512) or 8 float64 on the CPU; None where lanes do not apply:
    on a GPU (its threads are the lanes already) or where a lane would hold under four rows."""
    if arch not in (ti.x64, ti.arm64):
        return None
    w = 8 if real == ti.f64 else 16
    while w > 1 and -(-n // w) < 2 * GHOST:      # ghosts would outnumber a lane's rows
        w //= 2
    return w if w >= 4 else None


@ti.data_oriented
class Lanes:
    def __init__(self, physics, stencil, width, g):
        self.physics, self.stencil = physics, stencil
        self.model, self.state, self.params = physics.model, physics.state, physics.params
        self.features = physics.features
        n, W = self.model.n, width
        R = -(-n // W)
        self.n, self.W, self.R = n, W, R
        real = self.model.real
        self.real = real
        self.serial = self.model.loops.lanes
        # s[buffer, component, GHOST + ib, GHOST + j]: x, y, z, vx, vy, vz of lane chunks
        self.s = g.vector(W, real, (2, 6, R + 2 * GHOST, n + 2 * GHOST))
        self.w = g.vector(W, real, (R, n))       # inverse mass; 0 pinned or padding
        self.m = g.vector(W, real, (R, n))
        # inside[GHOST + d, ib]: 1 in lane l if row l*R + ib + d lies in the grid, else 0
        rows = np.arange(W)[None, :] * R + np.arange(R)[:, None]
        d = np.arange(-GHOST, GHOST + 1)[:, None, None]
        self.inside = g.vector(W, real, (2 * GHOST + 1, R))
        self._inside = ((rows + d >= 0) & (rows + d < n)).astype(self.model.np_real)

    def ready(self):
        """After the fields exist: the lane masks."""
        self.inside.from_numpy(self._inside)

    # ---- layout
    @ti.func
    def particle(self, ib, j, l):
        """Grid particle of lane l in chunk (ib, j), or -1 for padding rows past n."""
        i = l * self.R + ib
        p = -1
        if 0 <= i < self.n:
            p = i * self.n + j
        return p

    @ti.kernel
    def gather(self, b: ti.i32):
        """State fields -> lane buffer b (ghosts included), masses and inverse masses."""
        m, st, hand = self.model, self.state, self.physics.hand
        ti.loop_config(serialize=self.serial)
        for g, j in ti.ndrange(self.R + 2 * GHOST, self.n):
            ib = g - GHOST
            for l in ti.static(range(self.W)):
                # a ghost row belongs to the neighbouring lane: i = l*R + ib covers it
                i = l * self.R + ib
                if 0 <= i < self.n:
                    p = i * self.n + j
                    for k in ti.static(range(3)):
                        self.s[b, k, g, j + GHOST][l] = st.x[p][k]
                        self.s[b, 3 + k, g, j + GHOST][l] = st.v[p][k]
                    if 0 <= ib < self.R:
                        self.w[ib, j][l] = hand.inv_mass(m.w, p)
                        self.m[ib, j][l] = m.m[p]
                elif 0 <= ib < self.R:
                    self.w[ib, j][l] = 0.0
                    self.m[ib, j][l] = 0.0

    @ti.kernel
    def scatter(self, b: ti.i32):
        """Lane buffer b -> the State's x and v."""
        st = self.state
        ti.loop_config(serialize=self.serial)
        for ib, j in ti.ndrange(self.R, self.n):
            for l in ti.static(range(self.W)):
                p = self.particle(ib, j, l)
                if p >= 0:
                    for k in ti.static(range(3)):
                        st.x[p][k] = self.s[b, k, ib + GHOST, j + GHOST][l]
                        st.v[p][k] = self.s[b, 3 + k, ib + GHOST, j + GHOST][l]

    # ---- the substep
    @ti.kernel
    def advance_lanes(self, src: ti.i32):
        """One substep, W particles an iteration; reads buffer src, writes 1 - src."""
        for ib, j in ti.ndrange(self.R, self.n):
            self.step_chunk(src, ib, j)
        # ghosts in a pass of their own: stores of shifted lanes in the loop above would keep
        # LLVM from vectorising it
        ti.loop_config(serialize=True)
        for k, e, j in ti.ndrange(6, GHOST, self.n):
            self.exchange_ghosts(1 - src, k, e, j)

    @ti.kernel
    def advance_lanes_frame(self, substeps: ti.i32):
        """All the substeps of a frame in one serial kernel, for cloths so small that a
        parallel launch a substep would cost more than the work (state starts in buffer 0)."""
        ti.loop_config(serialize=True)
        for s in range(substeps):
            for ib, j in ti.ndrange(self.R, self.n):
                self.step_chunk(s % 2, ib, j)
            for k, e, j in ti.ndrange(6, GHOST, self.n):
                self.exchange_ghosts(1 - s % 2, k, e, j)

    @ti.func
    def exchange_ghosts(self, b, k, e, j):
        """Each lane's copy of its neighbours' edge rows, shifted by one lane: below lane l's
        first row sit lane l-1's last rows, above its last row lane l+1's first."""
        R, gj = ti.static(self.R), j + GHOST
        self.s[b, k, e, gj] = shift(self.s[b, k, R + e, gj], 1)
        self.s[b, k, R + GHOST + e, gj] = shift(self.s[b, k, GHOST + e, gj], -1)

    @ti.func
    def step_chunk(self, src, ib, j):
        """Chunk (ib, j) through one substep: gravity, drag (seed eq. 3), the grid's springs
        with dampers (seed eq. 4), symplectic or explicit Euler (eq. 7), collision projection
        (Mueller et al. 2007): Euler.advance's physics, lane by lane."""
        n = ti.static(self.n)
        prm = self.params
        dst = 1 - src
        h = prm.dt[None]
        explicit = prm.explicit[None] == 1
        kd = prm.kd[None]
        g = prm.gravity[None]
        mu = prm.friction[None]
        gi, gj = ib + GHOST, j + GHOST
        x0, x1, x2 = self.s[src, X, gi, gj], self.s[src, Y, gi, gj], self.s[src, Z, gi, gj]
        v0, v1, v2 = self.s[src, VX, gi, gj], self.s[src, VY, gi, gj], self.s[src, VZ, gi, gj]
        m, w = self.m[ib, j], self.w[ib, j]
        f0, f1, f2 = m * g[0], m * g[1], m * g[2]
        if ti.static(self.features.drag):
            s = drag_coefficient(m, prm.drag[None], v0, v1, v2, self.features.quadratic_drag)
            f0 -= s * v0
            f1 -= s * v1
            f2 -= s * v2
        for o in ti.static(self.stencil):
            di, dj, fam = ti.static(o[0], o[1], o[2])
            L = self.real(o[3])
            q, jq = gi + di, gj + dj
            k = spring_stiffness(prm.k_family[None][fam], fam, L, self.features.membrane)
            dx = x0 - self.s[src, X, q, jq]
            dy = x1 - self.s[src, Y, q, jq]
            dz = x2 - self.s[src, Z, q, jq]
            a = spring_coefficient(dx, dy, dz, v0 - self.s[src, VX, q, jq],
                                   v1 - self.s[src, VY, q, jq], v2 - self.s[src, VZ, q, jq],
                                   k, kd, L, push_only(fam, self.features.membrane))
            # columns outside the grid are ghosts (zeros): a scalar mask, no branch
            a *= self.inside[di + GHOST, ib] * ti.select(0 <= j + dj < n, 1.0, 0.0)
            f0 += a * dx
            f1 += a * dy
            f2 += a * dz
        # w = 0 (pinned, held, padding) holds a lane still
        y0, n0 = euler_update(x0, v0, f0, w, h, explicit)
        y1, n1 = euler_update(x1, v1, f1, w, h, explicit)
        y2, n2 = euler_update(x2, v2, f2, w, h, explicit)
        if ti.static(self.features.ground or self.features.spheres):
            y0, y1, y2, n0, n1, n2 = self.collide_lanes(y0, y1, y2, n0, n1, n2, w > 0, mu)
        out = ti.static([(X, y0), (Y, y1), (Z, y2), (VX, n0), (VY, n1), (VZ, n2)])
        for k in ti.static(range(6)):
            self.s[dst, k, gi, gj] = out[k][1]

    @ti.func
    def collide_lanes(self, x0, x1, x2, v0, v1, v2, moving, mu):
        """Ground and sphere projection with friction (Physics.collide_particle's), lane by lane."""
        md = self.model
        if ti.static(self.features.ground):
            x1, v0, v1, v2 = ground_contact(x1, v0, v1, v2, moving, md.ground_y[None], mu)
        for i in ti.static(range(self.features.spheres)):
            x0, x1, x2, v0, v1, v2 = sphere_contact(x0, x1, x2, v0, v1, v2, moving,
                                                    md.sphere_c[i], md.sphere_r[i], mu)
        return x0, x1, x2, v0, v1, v2


@ti.func
def shift(a, by: ti.template()):
    """Lanes moved by `by` (+1: lane l takes a[l - 1]); the lane shifted in is 0."""
    r = ti.zero(a)
    for l in ti.static(range(a.n)):
        if ti.static(0 <= l - by < a.n):
            r[l] = a[l - by]
    return r
