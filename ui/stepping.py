"""The panel's teaching controls: step 1 / 10 / 100 substeps at a time, and the step size
against its predicted stability limit (cloth/stability.py), so a class sees why it blew up."""
from concurrent.futures import ThreadPoolExecutor

from cloth import solvers, stability
from cloth.sim import Unstable

SUBSTEP_CHOICES = (1, 10, 100)


def advance_substeps(cloth, k):
    """k substeps now, outside a frame (Cloth.step's loop without the frame count): the hand
    moves to its target over them, time advances by k dt; raises Unstable as a frame does."""
    sc = cloth.params
    bad = cloth.run_substeps(k)
    cloth.time += k * sc.dt
    if bad >= 0:
        raise Unstable(cloth.frame, bad, sc)


_LIMITS = {}        # (topology id, what the limit depends on) -> (topology, future (w, limit))
_POOL = ThreadPoolExecutor(max_workers=1)    # drape's power iteration takes seconds: not in a frame


def _predict(top, scene):
    w, g = stability.fastest_mode(top, scene)
    return w, solvers.info(scene.integrator).stable_dt(w, g)


def step_report(cloth, wait=True):
    """(h, w h, predicted limit) of the cloth's integrator now: w is the fastest undamped
    frequency of its springs at rest (power iteration), the limit symplectic Euler's
    h^2 w^2 + 2 h g < 4, explicit Euler's h < g / w^2, or inf (seed section 3). With
    wait=False, (h, None, None) while the prediction is still being computed."""
    sc, top = cloth.params, cloth.top
    key = (id(top), sc.integrator, sc.ks, sc.ks_shear, sc.ks_bend, sc.kd, sc.drag, sc.drag_model)
    hit = _LIMITS.get(key)
    if hit is None or hit[0] is not top:
        if len(_LIMITS) > 64:
            _LIMITS.clear()
        hit = _LIMITS[key] = (top, _POOL.submit(_predict, top, sc))
    if not wait and not hit[1].done():
        return sc.dt, None, None
    w, lim = hit[1].result()
    return sc.dt, w * sc.dt, lim


def step_line(cloth, wait=True):
    h, wh, lim = step_report(cloth, wait)
    if wh is None:
        return f"h {h * 1e3:.4f} ms   (predicting the limit...)"
    said = "any (A-stable)" if lim == float("inf") else f"{lim * 1e3:.4f} ms"
    warn = "  > limit!" if h > lim else ""
    return f"h {h * 1e3:.4f} ms   w h {wh:.3g}   limit {said}{warn}"
