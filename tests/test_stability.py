"""The predicted stability limit against measured blow-ups."""
import dataclasses
import math

import numpy as np
import pytest

import scenes
from cloth import Unstable, grid, stability
from helpers import spring


def blows_up(c, steps=400):
    """The 0.1 m initial stretch grows tenfold (a spring through its anchor saturates, so
    growth, not infinity, is the sign), or the state turns non-finite."""
    try:
        for _ in range(steps):
            c.step()
            if abs(np.linalg.norm(c.x[1] - c.x[0]) - 1.0) > 1.0:
                return True
    except Unstable:
        return True
    return False


def test_single_spring_limit_is_two_over_omega():
    k, m = 100.0, 1.0
    c = spring(k, m, 0.01)
    h = stability.max_stable_dt(c.top, c.scene)
    assert h == pytest.approx(2 / math.sqrt(k / m), rel=1e-3)
    assert not blows_up(spring(k, m, 0.97 * h))
    assert blows_up(spring(k, m, 1.05 * h))


def test_damping_lowers_the_limit_as_predicted():
    k, m, kd = 100.0, 1.0, 2.0
    c = spring(k, m, 0.01, kd=kd)
    h = stability.max_stable_dt(c.top, c.scene)
    w, g = math.sqrt(k / m), kd / m
    assert h == pytest.approx((math.sqrt(g * g + 4 * w * w) - g) / (w * w), rel=1e-3)
    assert h < 2 / w
    assert not blows_up(spring(k, m, 0.97 * h, kd=kd))
    assert blows_up(spring(k, m, 1.05 * h, kd=kd))


@pytest.mark.parametrize("name", scenes.ORDER)
def test_shipped_scenes_run_inside_their_predicted_limit(name):
    sc = scenes.load(name)
    assert sc.dt < stability.max_stable_dt(grid.grid(sc), sc)


def hanging_by_an_edge(n=8):
    return dataclasses.replace(scenes.load("hanging"), n=n, pins=(), pinned_edges=("v0",)).validate()


def test_prediction_matches_bisection_on_a_small_cloth():
    sc = hanging_by_an_edge()
    s0 = dataclasses.replace(sc, strain_limit=0.0)
    pred = stability.max_stable_dt(grid.grid(s0), s0)
    meas = stability.measured_limit(sc, "symplectic_euler", t_end=0.15)
    # bisection to 0.5 %; the study finds 0.05-0.5 % on the shipped scenes
    assert pred == pytest.approx(meas, rel=0.01)


def test_a_pooled_stability_run_is_a_new_cloths_run():
    # measured_limit hands one cloth to every run of its bisection (is_stable's pool): after a
    # blow-up at a step past the limit, the next run must be bit for bit a new cloth's
    sc = hanging_by_an_edge()
    h = stability.max_stable_dt(grid.grid(sc), dataclasses.replace(sc, strain_limit=0.0))
    pool, fresh = {}, {}
    assert not stability.is_stable(sc, 3 * h, 0.1, pool=pool)
    assert stability.is_stable(sc, 0.5 * h, 0.1, pool=pool)
    assert stability.is_stable(sc, 0.5 * h, 0.1, pool=fresh)
    (a,), (b,) = pool.values(), fresh.values()
    assert a.frame == b.frame > 0
    assert np.array_equal(a.positions(), b.positions())
    assert np.array_equal(a.velocities(), b.velocities())


def test_explicit_euler_limit_is_damping_over_omega_squared():
    k, m, kd = 100.0, 1.0, 2.0
    c = spring(k, m, 0.01, integrator="explicit_euler", kd=kd)
    h = stability.max_stable_dt(c.top, c.scene)
    assert h == pytest.approx((kd / m) / (k / m), rel=1e-3)

    def energy_grows(hh):
        from helpers import energy_of_spring
        s = spring(k, m, hh, integrator="explicit_euler", kd=kd)
        e0 = energy_of_spring(s, k, m)
        for _ in range(600):
            s.step()
        return energy_of_spring(s, k, m) > e0
    assert not energy_grows(0.95 * h)
    assert energy_grows(1.05 * h)


@pytest.mark.parametrize("name", scenes.ORDER)
def test_a_finer_or_stiffer_cloth_gets_the_substeps_it_needs(name):
    """--set n=... or a 100 times stiffer ks without dt or substeps raises the substeps to 0.8 of
    the predicted limit and the cloth runs; it never lowers them, and a step the user fixed stays."""
    from cloth import Cloth
    from cloth.script import DragScript
    sc = scenes.load(name)
    n = 40 if name != "drape" else 64
    pairs = [f"n={n}", f"mass={sc.mass * (n / sc.n) ** 2}", f"ks={100 * sc.ks}"]
    asked = sc.with_overrides(pairs)
    raised, said = stability.fit_substeps(asked, ["n", "mass", "ks"])
    if sc.integrator == "xpbd":      # (rip) no step limit: nothing to raise, and it holds
        assert stability.max_stable_dt(grid.grid(asked), asked) == float("inf")
        assert (raised, said) == (asked, None)
    else:
        assert said and f"to {raised.substeps}" in said and raised.substeps > sc.substeps
        assert raised.dt * raised.substeps == pytest.approx(sc.frame_time)
        assert raised.dt <= 0.8 * stability.max_stable_dt(grid.grid(raised), raised) * 1.0001
    c = Cloth(raised)
    script = DragScript(c, raised.drags)
    for _ in range(5):
        script.before_frame()
        c.step()                              # would raise Unstable without the raise
    assert np.isfinite(c.positions()).all()
    fixed = sc.with_overrides(pairs + ["substeps=4"])
    assert stability.fit_substeps(fixed, ["n", "mass", "ks", "substeps"]) == (fixed, None)
    coarse = sc.with_overrides(["n=8", f"mass={sc.mass * (8 / sc.n) ** 2}"])
    assert stability.fit_substeps(coarse, ["n", "mass"]) == (coarse, None)     # never lowered
