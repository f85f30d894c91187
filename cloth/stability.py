"""The largest stable substep, predicted from stiffness, damping and masses before running.

For symplectic Euler on x'' = -w^2 x - g x' the step is stable while h^2 w^2 + 2 h g < 4
(the trace/determinant condition of its 2x2 update matrix), so h_max = (sqrt(g^2 + 4 w^2) - g) / w^2.
w^2 is the largest eigenvalue of M^-1 K at rest, found by power iteration on the symmetric
M^-1/2 K M^-1/2 (each spring adds k u u^T to its ends); g is the damping that mode feels
(Rayleigh quotient of the dampers' matrix D, same pattern with kd), plus linear drag.
Block Gershgorin (lambda_max <= max_i 2 sum_j k_ij / m_i) is the fallback for huge grids:
exact for a uniform chain (4k/m), about 2x too high for a grid with shear and bend springs.
"""
import dataclasses
import math

import numpy as np

from . import grid, solvers
from .physics import membrane, stiffness_np

POWER_ITERATION_MAX_PARTICLES = 300_000


def spring_constants(top, scene):
    """Each spring's k (N/m) under the scene's rule (physics.spring_stiffness)."""
    return stiffness_np((scene.ks, scene.ks_shear, scene.ks_bend), top.family, top.rest_length,
                        membrane(scene, top))


def _matvec(top, coeff, u, y):
    """(sum over springs of c u u^T between the two ends) applied to y, (P, 3) -> (P, 3)."""
    a, b = top.springs[:, 0], top.springs[:, 1]
    f = (coeff * np.einsum("ij,ij->i", u, y[a] - y[b]))[:, None] * u
    n = len(y)
    return np.stack([np.bincount(a, f[:, c], n) - np.bincount(b, f[:, c], n) for c in range(3)], 1)


def fastest_mode(top, scene, iters=300, tol=1e-5, seed=0):
    """(w, g): the highest undamped frequency of the springs at rest and that mode's damping."""
    if len(top.springs) == 0 or top.pinned.all():
        return 0.0, 0.0
    if len(top.mass) > POWER_ITERATION_MAX_PARTICLES:
        return bounds(top, scene)
    d = top.rest[top.springs[:, 1]] - top.rest[top.springs[:, 0]]
    u = d / np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]
    k = spring_constants(top, scene)
    s = np.where(top.pinned, 0.0, 1.0 / np.sqrt(top.mass))[:, None]    # M^-1/2, pins fixed
    rng = np.random.default_rng(seed)
    y = rng.standard_normal((len(top.mass), 3)) * s
    lam = 0.0
    for _ in range(iters):
        y /= np.linalg.norm(y)
        z = s * _matvec(top, k, u, s * y)
        new = float(np.sum(y * z))
        y = z
        if abs(new - lam) <= tol * abs(new):
            lam = new
            break
        lam = new
    y /= np.linalg.norm(y)
    g = float(np.sum(y * s * _matvec(top, np.full(len(k), scene.kd), u, s * y)))
    if scene.drag_model == "linear":
        g += scene.drag
    return float(np.sqrt(max(lam, 0.0))), g


def bounds(top, scene):
    """(w_max, g_max): Gershgorin bounds on the fastest frequency (rad/s) and damping (1/s)."""
    k = spring_constants(top, scene)
    free = ~top.pinned
    sk = np.bincount(top.springs.ravel(), np.repeat(k, 2), minlength=len(top.mass))
    sd = np.bincount(top.springs.ravel(), np.full(2 * len(k), scene.kd), minlength=len(top.mass))
    if not free.any() or not len(k):
        return 0.0, 0.0
    w2 = np.max(2 * sk[free] / top.mass[free])
    g = np.max(2 * sd[free] / top.mass[free])
    if scene.drag_model == "linear":
        g += scene.drag
    return float(np.sqrt(w2)), float(g)


def max_stable_dt(top, scene, integrator=None):
    """Predicted largest stable substep (s) for the scene's integrator (the registry's
    stable_dt of the fastest mode); inf for the A-stable ones. Explicit Euler amplifies every
    undamped oscillation (|1 + i w h| > 1): its limit comes only from damping."""
    w, g = fastest_mode(top, scene)
    return solvers.info(integrator or scene.integrator).stable_dt(w, g)


def stable_substeps(scene, margin=0.8):
    """Substeps a frame that put dt at `margin` of symplectic Euler's predicted limit for
    the scene's grid (finer or stiffer cloths need more)."""
    h = max_stable_dt(grid.grid(scene), dataclasses.replace(scene, integrator="symplectic_euler"))
    return max(1, math.ceil(scene.frame_time / (margin * h)))


RESIZING = ("n", "size", "mass", "ks", "ks_shear", "ks_bend", "kd")   # keys that move the limit


def fit_substeps(scene, changed, margin=0.8):
    """After --set changed the grid, the mass or a stiffness (`changed`: the keys set) and not
    dt or substeps, raise (never lower) the substeps so dt sits at `margin` of the predicted
    limit. Returns (scene, one line saying so, or None)."""
    if not set(changed) & set(RESIZING) or set(changed) & {"dt", "substeps"}:
        return scene, None
    h = max_stable_dt(grid.grid(scene), scene)
    if not math.isfinite(h) or scene.dt <= margin * h:
        return scene, None
    k = math.ceil(scene.frame_time / (margin * h))
    if k <= scene.substeps:
        return scene, None
    out = dataclasses.replace(scene, substeps=k, dt=scene.frame_time / k).validate()
    return out, (f"substeps raised from {scene.substeps} to {k} (dt={out.dt:.3g} s, {margin:g} of "
                 f"the predicted limit {h:.3g} s of {scene.integrator}); set dt or substeps to fix the step")


def fit_in_stages(scene, stages, margin=0.8):
    """--set pairs in stages (a lesson's values, then the user's): each stage applied to the
    last, its substeps fitted to the keys it set, so a step one stage fixed yields to a later
    stage that resizes without fixing it, as a scene's declared step does. (scene, lines
    saying what was raised)."""
    said = []
    for pairs in stages:
        if not pairs:
            continue
        scene, line = fit_substeps(scene.with_overrides(pairs),
                                   [p.split("=", 1)[0].strip() for p in pairs], margin)
        said += [line] if line else []
    return scene, said


def advice(top, scene):
    """A one-line warning when dt exceeds the predicted limit, else None."""
    h = max_stable_dt(top, scene)
    if scene.dt <= h:
        return None
    need = int(np.ceil(scene.substeps * scene.dt / (0.9 * h)))
    return (f"warning: dt={scene.dt:.3g} s exceeds the predicted stability limit {h:.3g} s of "
            f"{scene.integrator}; expect it to blow up or jitter. Try --set substeps={need} "
            f"(dt={scene.substeps * scene.dt / need:.3g}) or a lower ks")


def is_stable(scene, dt, t_end, seed=0, strain_cap=0.5, pool=None):
    """Is the scene's spring system stable at substep dt? The cloth starts at rest with a small
    seeded random velocity in every particle (exciting every mode) and no gravity, wind,
    tearing or hand, which leaves exactly the question the prediction answers: a stable run
    loses that energy to the dampers and drag, an unstable one grows it (explicit Euler's slow
    blow-up shows so long before a NaN), or ends non-finite or over-stretched. `pool`: a dict
    that keeps the cloth for the next call on the same scene (reset, at its new step: dt and
    substeps are live values), so a bisection compiles once; the same run as a new cloth's."""

    from .sim import Cloth, Unstable, reuse
    k = max(1, round(0.01 / dt))                     # frames of about 10 ms
    sc = dataclasses.replace(scene, dt=dt, substeps=k, strain_limit=0.0, tear_strain=0.0,
                             drags=(), gravity=0.0, wind=(0.0, 0.0, 0.0))
    c = reuse(pool, sc, lambda: Cloth(sc, seed=seed), seed)
    noise = np.random.default_rng(seed).normal(0.0, 0.01, (c.capacity, 3))
    c.v.from_numpy(np.where(c.top.pinned[:, None] if c.capacity == len(c.top.pinned) else False,
                            0.0, noise).astype(c.model.np_real))
    energy = []
    try:
        while c.time < t_end:
            c.step()
            if c.spring_strains((0, 1)).max() > strain_cap:
                return False
            st = c.stats()
            energy.append(st["kinetic_energy"] + st["potential_energy"])
    except Unstable:
        return False
    return energy[-1] <= energy[0]


def measured_limit(scene, integrator, t_end=0.3, rel=0.005, seed=0):
    """The largest stable substep found by bisection (geometric), within rel."""
    sc = dataclasses.replace(scene, integrator=integrator)
    guess = max_stable_dt(grid.grid(sc), dataclasses.replace(sc, strain_limit=0.0))
    lo, hi = guess / 3, guess * 2.5        # brackets that do not put the guess on a midpoint
    pool = {}                               # one cloth for every run (is_stable)
    while not is_stable(sc, lo, t_end, seed, pool=pool):
        lo, hi = lo / 4, lo
    while is_stable(sc, hi, t_end, seed, pool=pool):
        lo, hi = hi, hi * 4
    while hi / lo > 1 + rel:
        mid = (lo * hi) ** 0.5
        if is_stable(sc, mid, t_end, seed, pool=pool):
            lo = mid
        else:
            hi = mid
    return lo
