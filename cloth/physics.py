"""The physics of one spring, one constraint, one external force, one contact: pure Taichi
functions, values in and forces or corrections out, so each can be tested on its own.

The force, integration and contact functions take their vectors by components (dx, dy, dz
...) and branch only through ti.select, so one function serves a single particle (scalar
components) and the SIMD lanes of solvers/lanes.py (W-wide vector components): the fast path
and the step-by-step path compute the same physics with the same arithmetic."""
import numpy as np
import taichi as ti

EPS = 1e-12


def membrane(scene, top):
    """Is this cloth on the membrane rule? A sheet is (unless its scene says "rope"); a 1-D
    chain (no triangles) always keeps the rope's rule."""
    return scene.spring_scaling == "membrane" and len(top.triangles) > 0


def stiffness_np(kfam, family, L, membrane):
    """Each spring's k (N/m) from its family's parameter (numpy; see spring_stiffness)."""
    kf = np.asarray(kfam, float)[family]
    L = np.maximum(L, 1e-12)
    if not membrane:
        return kf / L
    return np.where(family == 2, kf / (L * L), kf)


@ti.func
def spring_stiffness(kf, fam, L, membrane: ti.template()):
    """k of a spring of rest length L and family fam from its family's parameter kf.
    Rope rule: k = ks / L (ks in N on strain: a chain's stretch does not change with n).
    Membrane rule (a sheet): in-plane k = ks (N/m): a square lattice of equal springs has a
    2-D stiffness of k whatever its spacing, where k = ks / L made a finer sheet stiffer (more
    springs share a load); bend k = ks_bend / L^2 (ks_bend in N m), the exponent at which the
    drape of a sheet hung from two corners converges under refinement (docs/physics/material.md).
    kd stays per spring in both: a damper's stress, like a spring's, is then independent of L.
    On the membrane rule a bend spring only pushes (push_only)."""
    inv = 1.0 / ti.max(L, 1e-12)
    k = kf * inv
    if ti.static(membrane):
        k = ti.select(fam == 2, kf * inv * inv, kf)
    return k


@ti.func
def push_only(fam, membrane: ti.template()):
    """1.0 for a spring that acts only while compressed, else 0.0. On the membrane rule the
    bend springs: bending shortens their chord, and in-plane tension is the structural and
    shear springs' job. A bend spring that also pulled (k ~ 1 / L^2) would make a finer sheet
    stiffer in-plane: the hung sheet's stretch fell from 1.77 mm at n = 32 to 1.65 at 64 and
    1.24 at 128 (python -m bench.refinement) before bend springs pushed only."""
    out = 0.0
    if ti.static(membrane):
        out = ti.select(fam == 2, 1.0, 0.0)
    return out


@ti.func
def spring_coefficient(dx, dy, dz, du, dv, dw, k, kd, L, push):
    """A Hooke spring with damper (Provot 1995; Bartels 2014, the seed's eq. 4) on particle 1,
    as the coefficient a of F1 = a x12 for x12 = (dx, dy, dz), v12 = (du, dv, dw):
    F1 = -(k (|x12| - L) + kd (v12 . u)) u with u = x12 / |x12|. At zero length x12 = 0, so the
    spring pushes nothing (|x12| is floored at EPS: no NaN). push = 1: a spring that only
    pushes (push_only): the spring and its damper act while their force pushes the ends apart
    (a force that is continuous, so rounding cannot flip it by a jump)."""
    l2 = ti.max(dx * dx + dy * dy + dz * dz, EPS * EPS)
    inv = ti.rsqrt(l2)              # 1 / |x12|: one instruction, also on SIMD lanes
    length = l2 * inv
    t = hooke_pull(k, length, L) + damper_pull(kd, du * dx + dv * dy + dw * dz, inv)
    return ti.select(push * t > 0.0, 0.0 * t, -t * inv)


@ti.func
def hooke_pull(k, length, L):
    """A Hooke spring's pull along u (seed eq. 4, its first term): k (|x12| - L)."""
    return k * (length - L)


@ti.func
def damper_pull(kd, v12_dot_x12, inv):
    """A spring's damper's pull along u (seed eq. 4, its second term): kd (v12 . u), given
    v12 . x12 and inv = 1 / |x12|."""
    return kd * v12_dot_x12 * inv


@ti.func
def tether_bound(l2, vd, L, free):
    """A long-range attachment (Kim et al. 2012) to a pin at x12 = x - x_pin (l2 = |x12|^2,
    vd = v . x12): (f, g) with x += f x12, v -= g x12. Past its rest distance L, a free
    particle goes back onto that sphere and its velocity loses its outward part (an inelastic
    bound: one the hand dragged past it and let go is not flung back); else (0, 0), and
    where not `free` (a comparison: tethered, neither pinned nor held). Componentwise:
    scalars or SIMD lanes."""
    inv = ti.rsqrt(ti.max(l2, EPS * EPS))
    on = free & (l2 * inv > L)
    return ti.select(on, L * inv - 1.0, 0.0), ti.select(on, ti.max(vd * inv, 0.0) * inv, 0.0)


@ti.func
def xpbd_compliance(k, kd, h):
    """XPBD's alpha~ = 1 / (k h^2) and gamma = kd / (k h) (Macklin et al. 2016, eq. 18 and 26:
    compliance alpha = 1/k, damping beta = kd)."""
    return 1.0 / (k * h * h), kd / (k * h)


@ti.func
def xpbd_dlambda(C, lam, rate, alpha, gamma, wsum, share):
    """XPBD's update of one distance constraint (Macklin et al. 2016, eq. 18) with its
    damping (eq. 26), alpha~ and gamma from xpbd_compliance:
    dlambda = (-C - alpha~ lambda - gamma rate) / ((1 + gamma) wsum + alpha~), rate = u . (x - x0).
    share scales k and kd (a torn edge's share, the lanes' alive mask: 0 gives 0, no division
    by it): the update multiplied through by it. Componentwise: scalars or SIMD lanes."""
    return (share * (-C) - alpha * lam - share * gamma * rate) / (
        (1.0 + gamma) * wsum * share + alpha)


@ti.func
def kinematic(goal, x, h):
    """A particle the hand holds (cloth/hand.py), now at x: it lands on its goal at the end of
    the substep, with the velocity that takes it there, (goal - x) / h. Componentwise or
    vectors."""
    return goal, (goal - x) / h


@ti.func
def speed_cap(speed, vmax):
    """The factor that brings a velocity of this speed down to vmax (1 where it is slower):
    self-collision's cap (cloth/selfcollision.py). Componentwise: scalars or SIMD lanes."""
    return ti.select(speed > vmax, vmax / ti.max(speed, EPS), 1.0)


@ti.func
def spring_force(x1, x2, v1, v2, k, kd, L, push):
    """Force on particle 1 of a Hooke spring with damper (seed eq. 4), as a vector."""
    x12, v12 = x1 - x2, v1 - v2
    return spring_coefficient(x12[0], x12[1], x12[2], v12[0], v12[1], v12[2], k, kd, L, push) * x12


@ti.func
def drag_coefficient(m, dc, v0, v1, v2, quadratic: ti.template()):
    """Air drag (seed eq. 3) as s in F = -s v: quadratic s = m dc |v|, or linear s = m dc."""
    s = m * dc
    if ti.static(quadratic):
        s *= ti.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    return s


@ti.func
def euler_update(x, v, f, w, h, explicit):
    """One step of symplectic Euler (v from the force, then x with the new v) or, with
    `explicit`, explicit Euler (seed eq. 7: x advances with the old v). w is the inverse mass
    (0 holds the particle still); x, v, f componentwise or whole vectors."""
    vn = v + h * w * f
    return x + h * ti.select(explicit, v, vn), vn


@ti.func
def ground_contact(x1, v0, v1, v2, moving, gy, mu):
    """A particle below the ground y = gy goes onto it; the velocity into it is removed and
    Coulomb friction takes up to mu times that from the tangential part (Mueller et al. 2007).
    Componentwise (x1 is the height); `moving`: only free particles collide."""
    hit = moving & (x1 < gy)
    x1 = ti.select(hit, gy, x1)
    into = hit & (v1 < 0)
    vn = -v1
    st = ti.sqrt(v0 * v0 + v2 * v2)
    fr = ti.select(into & (st > EPS), ti.min(1.0, mu * vn / ti.max(st, EPS)), 0.0)
    v1 = ti.select(into, 0.0, v1)
    v0 -= fr * v0
    v2 -= fr * v2
    return x1, v0, v1, v2


@ti.func
def sphere_contact(x0, x1, x2, v0, v1, v2, moving, ctr, rad, mu):
    """A particle inside a sphere goes to its surface along the radius (straight up from
    the centre), then as contact_velocity: the inward velocity removed, Coulomb friction on
    the rest (Mueller et al. 2007, section 3.5). Componentwise."""
    dx, dy, dz = x0 - ctr[0], x1 - ctr[1], x2 - ctr[2]
    l = ti.sqrt(dx * dx + dy * dy + dz * dz)
    hit = moving & (l < rad)
    far = l > EPS
    inv = 1.0 / ti.max(l, EPS)
    nx = ti.select(far, dx * inv, 0.0)
    ny = ti.select(far, dy * inv, 1.0)
    nz = ti.select(far, dz * inv, 0.0)
    x0 = ti.select(hit, ctr[0] + rad * nx, x0)
    x1 = ti.select(hit, ctr[1] + rad * ny, x1)
    x2 = ti.select(hit, ctr[2] + rad * nz, x2)
    vn = v0 * nx + v1 * ny + v2 * nz
    into = hit & (vn < 0)
    u0, u1, u2 = v0 - vn * nx, v1 - vn * ny, v2 - vn * nz
    st = ti.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    fr = ti.select(st > EPS, ti.min(1.0, -mu * vn / ti.max(st, EPS)), 0.0)
    v0 = ti.select(into, u0 - fr * u0, v0)
    v1 = ti.select(into, u1 - fr * u1, v1)
    v2 = ti.select(into, u2 - fr * u2, v2)
    return x0, x1, x2, v0, v1, v2


@ti.func
def wind_coefficient(nx, ny, nz, v0, v1, v2, wind, wc):
    """Wind on the surface normal (seed eq. 3): F = wc (n . (W - v)) A n, as the coefficient c
    of F = c (nx, ny, nz), where (nx, ny, nz) is A n (a third of the area-weighted normal of the
    particle's triangles). Componentwise, for one particle or SIMD lanes."""
    a2 = nx * nx + ny * ny + nz * nz
    rate = (wind[0] - v0) * nx + (wind[1] - v1) * ny + (wind[2] - v2) * nz
    return ti.select(a2 > EPS * EPS, wc * rate * ti.rsqrt(ti.max(a2, EPS * EPS)), 0.0)


@ti.func
def strain_correction(x1, x2, w1, w2, L, limit):
    """Provot 1995 strain limit: if |x12| > (1 + limit) L, move both ends back to that length,
    split by inverse mass (a pinned end, w = 0, does not move). Returns c with
    dx1 = w1 c and dx2 = -w2 c (Mueller et al. 2007, eq. 9 with stiffness 1)."""
    x12 = x1 - x2
    l = x12.norm()
    lmax = (1.0 + limit) * L
    dx = ti.zero(x12)
    if l > lmax and w1 + w2 > 0 and l > EPS:
        dx = -(l - lmax) / (l * (w1 + w2)) * x12
    return dx


@ti.func
def project_box(x, v, lo, hi, mu):
    """Push a particle inside an axis-aligned box out through the nearest face."""
    inside = (x > lo).all() and (x < hi).all()
    xo, vo = x, v
    if inside:
        best = x[0] * 0.0 + 1e30
        axis, side = 0, 1.0
        for a in ti.static(range(3)):
            if x[a] - lo[a] < best:
                best, axis, side = x[a] - lo[a], a, -1.0
            if hi[a] - x[a] < best:
                best, axis, side = hi[a] - x[a], a, 1.0
        nrm = ti.zero(x)
        nrm[axis] = side
        xo[axis] = hi[axis] if side > 0 else lo[axis]
        vo = contact_velocity(v, nrm, mu)
    return xo, vo


@ti.func
def contact_velocity(v, nrm, mu):
    """Remove the velocity into the surface; friction removes up to mu times that much of
    the tangential velocity (Coulomb)."""
    vo = v
    vn = v.dot(nrm)
    if vn < 0:
        vo = v - vn * nrm
        st = vo.norm()
        if st > EPS:
            vo -= ti.min(1.0, -mu * vn / st) * vo
    return vo


@ti.func
def sweep_box(x0, x1, v, lo, hi):
    """Continuous collision with a box: if the step from x0 to x1 passes through the box
    (entering and leaving it, so that the end point is outside and projection would miss it),
    stop at the entry point and cancel the velocity into the face it hit."""
    t_in = x0[0] * 0.0          # typed like x0 (float32 or float64)
    t_out = t_in + 1.0
    axis = -1
    d = x1 - x0
    hit = True
    for a in ti.static(range(3)):
        if ti.abs(d[a]) < EPS:
            if x0[a] < lo[a] or x0[a] > hi[a]:
                hit = False
        else:
            ta, tb = (lo[a] - x0[a]) / d[a], (hi[a] - x0[a]) / d[a]
            t0, t1 = ti.min(ta, tb), ti.max(ta, tb)
            if t0 > t_in:
                t_in, axis = t0, a
            t_out = ti.min(t_out, t1)
    xo, vo = x1, v
    if hit and axis >= 0 and t_in <= t_out and 0.0 < t_in < 1.0:
        xo = x0 + (t_in - 1e-4) * d
        nrm = ti.zero(x0)
        nrm[axis] = -1.0 if d[axis] > 0 else 1.0
        vo = contact_velocity(v, nrm, 0.0)
    return xo, vo
