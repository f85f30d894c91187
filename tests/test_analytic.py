"""Closed-form cases: the integrators and forces reproduce known discrete answers."""
import math

import numpy as np
import pytest

import scenes
from helpers import energy_of_spring, particle, small, spring


def crossings(values, h):
    """Times of upward zero crossings (linear interpolation)."""
    v = np.asarray(values)
    idx = np.nonzero((v[:-1] < 0) & (v[1:] >= 0))[0]
    return (idx + v[idx] / (v[idx] - v[idx + 1])) * h


@pytest.mark.parametrize("h", [0.02, 0.05, 0.1])
def test_symplectic_spring_period_matches_discrete_formula(h):
    k, m = 100.0, 1.0
    w = math.sqrt(k / m)
    c = spring(k, m, h)
    ext = []
    for _ in range(int(20 * 2 * math.pi / w / h)):
        c.step()
        ext.append(-c.x[1][1] - 1.0)
    t = crossings(ext, h)
    measured = (t[-1] - t[0]) / (len(t) - 1)
    predicted = 2 * math.pi * h / (2 * math.asin(h * w / 2))
    assert measured == pytest.approx(predicted, rel=2e-4)
    # and it differs from the continuous period by more than the tolerance when h w is large
    if h >= 0.05:
        assert abs(measured - 2 * math.pi / w) > 5e-3 * measured


def test_explicit_euler_energy_grows_by_one_plus_wh_squared_per_step():
    k, m, h = 100.0, 1.0, 0.01
    c = spring(k, m, h, integrator="explicit_euler")
    e0 = energy_of_spring(c, k, m)
    steps = 40
    for _ in range(steps):
        c.step()
    growth = energy_of_spring(c, k, m) / e0
    assert growth == pytest.approx((1 + (math.sqrt(k / m) * h) ** 2) ** steps, rel=1e-9)
    assert growth > 1.4


def test_symplectic_energy_stays_bounded():
    k, m, h = 100.0, 1.0, 0.05
    c = spring(k, m, h)
    e0 = energy_of_spring(c, k, m)
    es = []
    for _ in range(400):
        c.step()
        es.append(energy_of_spring(c, k, m))
    # the energy oscillates within a step-size-dependent band (a conserved shadow energy)
    # but does not drift: the envelope of the last quarter equals that of the first
    q = len(es) // 4
    assert max(es[-q:]) == pytest.approx(max(es[:q]), rel=1e-3)
    assert min(es[-q:]) == pytest.approx(min(es[:q]), rel=1e-3)
    assert max(es) / e0 < 1.5


@pytest.mark.parametrize("integrator,sign", [("symplectic_euler", +1), ("explicit_euler", -1)])
def test_free_fall_error_is_plus_minus_g_h_t_over_2(integrator, sign):
    g, h, n = 9.81, 0.01, 100
    c = particle(h, integrator, g)
    for _ in range(n):
        c.step()
    t = n * h
    fallen = -c.x[0][1]
    assert fallen - 0.5 * g * t * t == pytest.approx(sign * g * h * t / 2, rel=1e-9)


def test_spring_force_is_hooke_plus_damper_and_safe_at_zero_length():
    import taichi as ti
    from cloth.physics import spring_force

    out = ti.Vector.field(3, ti.f64, 5)
    v3 = ti.types.vector(3, ti.f64)

    @ti.kernel
    def probe():
        # x12 = (2, 0, 0), L = 1.5, k = 10, kd = 3, v1 - v2 = (1, 4, 0): F = -(10*0.5 + 3*1) u
        out[0] = spring_force(v3(2, 0, 0), v3(0, 0, 0), v3(1, 4, 0), v3(0, 0, 0), 10.0, 3.0, 1.5, 0.0)
        out[1] = spring_force(v3(1, 1, 1), v3(1, 1, 1), v3(1, 0, 0), v3(0, 0, 0), 10.0, 3.0, 0.0, 0.0)
        # a spring that only pushes (a membrane's bend spring): nothing while it pulls,
        # Hooke plus damper while it pushes: x12 = (1, 0, 0), L = 1.5: F = -(10 (-0.5) + 3) u
        out[2] = spring_force(v3(2, 0, 0), v3(0, 0, 0), v3(1, 4, 0), v3(0, 0, 0), 10.0, 3.0, 1.5, 1.0)
        out[3] = spring_force(v3(1, 0, 0), v3(0, 0, 0), v3(1, 4, 0), v3(0, 0, 0), 10.0, 3.0, 1.5, 1.0)
        # compressed but opening faster than the spring pushes: 10 (-0.5) + 3 * 6 > 0, nothing
        out[4] = spring_force(v3(1, 0, 0), v3(0, 0, 0), v3(6, 0, 0), v3(0, 0, 0), 10.0, 3.0, 1.5, 1.0)

    probe()
    assert np.allclose(out[0].to_numpy(), [-8.0, 0.0, 0.0])
    assert np.array_equal(out[1].to_numpy(), [0.0, 0.0, 0.0])
    assert np.array_equal(out[2].to_numpy(), [0.0, 0.0, 0.0])
    assert np.allclose(out[3].to_numpy(), [2.0, 0.0, 0.0])
    assert np.array_equal(out[4].to_numpy(), [0.0, 0.0, 0.0])


def test_pins_stay_exactly_in_place():
    from cloth import Cloth
    sc = small(scenes.load("hanging"), n=12)
    c = Cloth(sc)
    pinned = np.nonzero(c.top.pinned)[0]
    rest = c.positions()[pinned].copy()
    for _ in range(20):
        c.step()
    assert len(pinned) == 2
    assert np.array_equal(c.positions()[pinned], rest)
    assert np.abs(c.positions() - c.top.rest).max() > 0.1     # the rest of it moved


def test_cloth_at_rest_stays_at_rest():
    from cloth import Cloth
    import taichi as ti
    sc = small(scenes.load("hanging"), n=12, gravity=0.0, wind=(0.0, 0.0, 0.0))
    c = Cloth(sc, real=ti.f64)
    x0 = c.positions().copy()
    for _ in range(20):
        c.step()
    assert np.abs(c.positions() - x0).max() < 1e-9
    assert np.abs(c.velocities()).max() < 1e-8
