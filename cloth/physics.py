"""The physics of one spring, one constraint, one external force: pure Taichi functions,
values in and forces or corrections out, so each can be tested on its own."""
import taichi as ti

EPS = 1e-12


@ti.func
def spring_force(x1, x2, v1, v2, k, kd, L):
    """Force on particle 1 of a Hooke spring with damper (Provot 1995; seed eq. 4):
    F = -k (|x12| - L) u - kd ((v1 - v2) . u) u,  u = x12 / |x12|.
    A zero-length spring has no direction: it exerts no force instead of a NaN."""
    x12 = x1 - x2
    l = x12.norm()
    f = ti.zero(x12)
    if l > EPS:
        u = x12 / l
        f = -(k * (l - L) + kd * (v1 - v2).dot(u)) * u
    return f


@ti.func
def drag_force(m, v, dc, quadratic: ti.template()):
    """Air drag (seed eq. 3): quadratic F = -m dc |v| v, or linear F = -m dc v."""
    f = -m * dc * v
    if ti.static(quadratic):
        f *= v.norm()
    return f


@ti.func
def wind_force(area_normal, v, wind, wc):
    """Wind on the surface normal (seed eq. 3): F = wc (n . (W - v)) A n, where area_normal
    is A n (a third of the area-weighted normal of the particle's triangles)."""
    a = area_normal.norm()
    f = ti.zero(v)
    if a > EPS:
        f = wc * (wind - v).dot(area_normal) / a * area_normal
    return f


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
def project_sphere(x, v, c, r, mu):
    """Push a particle inside a sphere to its surface, cancel the inward velocity and apply
    Coulomb friction to the tangential part (Mueller et al. 2007, section 3.5)."""
    d = x - c
    l = d.norm()
    xo, vo = x, v
    if l < r:
        nrm = ti.zero(x)
        nrm[1] = 1.0
        if l > EPS:
            nrm = d / l
        xo = c + r * nrm
        vo = contact_velocity(v, nrm, mu)
    return xo, vo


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
