"""BDF2 (cloth/solvers/bdf2.py), the first solver added through the registry: its exact
recurrence on one spring, second order, less artificial damping than backward Euler, and its
history carried by the state through tears and restarts."""
import dataclasses
import math

import numpy as np
import pytest

import scenes
from bench import study
from cloth import Cloth, solvers
from cloth.script import DragScript
from helpers import energy_of_spring, mesh_problems, small, spring, small_tear

K, M = 100.0, 1.0
W = math.sqrt(K / M)


def extension(c):
    x = c.positions().astype(np.float64)
    return float(np.linalg.norm(x[1] - x[0]) - 1.0)


def bdf2_recurrence(h, steps, e=0.1, v=0.0):
    """The spring's extension under BDF2 by hand: a backward Euler step, then
    (1 + a^2 w^2) dv = (v_n - v_{n-1}) / 3 - a w^2 (e_n + y), y = (e_n - e_{n-1}) / 3 + a v_n,
    a = 2h/3, e_{n+1} = e_n + (e_n - e_{n-1}) / 3 + a v_{n+1}."""
    v1 = (v - h * W * W * e) / (1 + (h * W) ** 2)
    ep, vp, e, v = e, v, e + h * v1, v1
    out, a = [e], 2 * h / 3
    for _ in range(steps - 1):
        y = (e - ep) / 3 + a * v
        dv = ((v - vp) / 3 - a * W * W * (e + y)) / (1 + (a * W) ** 2)
        vn = v + dv
        ep, vp, e, v = e, v, e + (e - ep) / 3 + a * vn, vn
        out.append(e)
    return out


def test_the_registry_brings_bdf2_everywhere():
    assert "bdf2" in solvers.NAMES and solvers.info("bdf2").order == 2
    from cloth.scene import INTEGRATORS
    assert "bdf2" in INTEGRATORS                       # --set integrator=bdf2 validates
    assert solvers.info("bdf2").stable_dt(1e4, 0.0) == math.inf


@pytest.mark.parametrize("h", [0.01, 0.05])
def test_bdf2_follows_its_recurrence_on_one_spring(h):
    c = spring(K, M, h, integrator="bdf2", cg_tol=1e-12)
    want = bdf2_recurrence(h, 40)
    got = []
    for _ in range(40):
        c.step()
        got.append(extension(c))
    assert np.abs(np.array(got) - want).max() < 1e-12


def error_at(integrator, h, t=0.5):
    c = spring(K, M, h, integrator=integrator, cg_tol=1e-12)
    for _ in range(round(t / h)):
        c.step()
    return abs(extension(c) - 0.1 * math.cos(W * t))


def test_bdf2_is_second_order_and_backward_euler_first():
    ratio = {i: error_at(i, 0.01) / error_at(i, 0.005) for i in ("bdf2", "implicit_euler")}
    assert ratio["bdf2"] == pytest.approx(4.0, rel=0.2)
    assert ratio["implicit_euler"] == pytest.approx(2.0, rel=0.2)


def test_bdf2_keeps_more_of_the_motion_than_backward_euler():
    # one spring at w h = 0.5: backward Euler keeps 1 / (1 + (w h)^2) of the energy a step
    kept = {}
    for integ in ("implicit_euler", "bdf2"):
        c = spring(K, M, 0.05, integrator=integ, cg_tol=1e-12)
        e0 = energy_of_spring(c, K, M)
        for _ in range(20):
            c.step()
        kept[integ] = energy_of_spring(c, K, M) / e0
    assert kept["implicit_euler"] == pytest.approx(0.8 ** 20, rel=1e-6)
    assert kept["bdf2"] > 20 * kept["implicit_euler"] and kept["bdf2"] < 1.0


def test_bdf2_at_one_step_a_frame_keeps_more_of_the_swing_than_backward_euler():
    # the study's KE/ref on hanging 12 at h = 1/60 s: the motion left at 0.5 s
    sc = study.hanging(12)
    ke = {i: study.run(sc, i, 1, False, timed=False)["kinetic_energy"]
          for i in ("implicit_euler", "bdf2")}
    assert ke["bdf2"] > 1.1 * ke["implicit_euler"]          # 0.83 against 0.73 of the reference


def test_a_split_particle_inherits_its_parents_history():
    sc = small(small_tear(), n=16, integrator="bdf2")
    c = Cloth(sc)
    xp, vp = c.solver.x_prev, c.solver.v_prev
    checked = []
    notify = c.notify_model_changed

    def check(change):                  # right after the tear model's edit
        notify(change)
        a, b = xp.to_numpy(), vp.to_numpy()
        for parent, child in change.splits:
            assert np.array_equal(a[child], a[parent]) and np.array_equal(b[child], b[parent])
            checked.append(child)
    c.notify_model_changed = check
    script = DragScript(c, sc.drags)
    for _ in range(90):
        script.before_frame()
        c.step()
    assert len(checked) > 5 and c.tearing.breaks > 0 and mesh_problems(c) == []
    assert np.isfinite(c.positions()).all()


def test_a_new_dt_restarts_the_history_with_a_backward_euler_step():
    c = spring(K, M, 0.05, integrator="bdf2", cg_tol=1e-12)
    for _ in range(5):
        c.step()
    assert c.solver.started[None] == 1
    c.set_params(dataclasses.replace(c.params, dt=0.02))
    assert c.solver.started[None] == 0
