"""The panel's teaching controls: step 1 / 10 / 100 substeps at a time, and the step size
against its predicted stability limit (cloth/stability.py), so a class sees why it blew up."""
from cloth import solvers, stability
from cloth.sim import Unstable

SUBSTEP_CHOICES = (1, 10, 100)


def advance_substeps(cloth, k):
    """k substeps now, outside a frame (Cloth.step's loop without the frame count): the hand
    moves to its target over them, time advances by k dt; raises Unstable as a frame does."""
    sc, solver = cloth.params, cloth.solver
    moving = cloth.hand.start_frame() is not None
    for s in range(k):
        if moving:
            cloth.hand.at_substep(s, k)
        cloth.substep(s)
    if hasattr(solver, "end_frame"):        # a fused path's ping-pong buffers back in place
        solver.end_frame(k)
    cloth.hand.end_frame()
    cloth.time += k * sc.dt
    bad = cloth.physics.find_nonfinite()
    if bad >= 0:
        raise Unstable(cloth.frame, bad, sc)


_LIMITS = {}        # (topology id, what the limit depends on) -> (topology, w, limit)


def step_report(cloth):
    """(h, w h, predicted limit) of the cloth's integrator now: w is the fastest undamped
    frequency of its springs at rest (power iteration), the limit symplectic Euler's
    h^2 w^2 + 2 h g < 4, explicit Euler's h < g / w^2, or inf (seed section 3)."""
    sc, top = cloth.params, cloth.top
    key = (id(top), sc.integrator, sc.ks, sc.ks_shear, sc.ks_bend, sc.kd, sc.drag, sc.drag_model)
    hit = _LIMITS.get(key)
    if hit is None or hit[0] is not top:
        if len(_LIMITS) > 64:
            _LIMITS.clear()
        w, g = stability.fastest_mode(top, sc)
        hit = _LIMITS[key] = (top, w, solvers.info(sc.integrator).stable_dt(w, g))
    return sc.dt, hit[1] * sc.dt, hit[2]


def step_line(cloth):
    h, wh, lim = step_report(cloth)
    said = "any (A-stable)" if lim == float("inf") else f"{lim * 1e3:.4f} ms"
    warn = "  > limit!" if h > lim else ""
    return f"h {h * 1e3:.4f} ms   w h {wh:.3g}   limit {said}{warn}"
