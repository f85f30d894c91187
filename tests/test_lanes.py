"""The SIMD lane substep (cloth/solvers/lanes.py) computes what the scalar one-pass substep does."""
import dataclasses

import numpy as np
import pytest
import taichi as ti

import scenes
from cloth import Cloth, Sphere
from helpers import small


def both(sc, real=ti.f32):
    a, b = Cloth(sc, real=real), Cloth(sc, real=real)
    assert a.solver.lanes is not None
    b.solver.lanes = None               # the scalar `advance`
    b.solver.second_buffer()
    return a, b


@pytest.mark.parametrize("n", [32, 37, 64])       # 37: rows that do not fill the last lanes
def test_lanes_match_the_scalar_substep_on_the_drape(n):
    sc = small(scenes.load("drape"), n=n, size=(n - 1) / n, mass=float(n * n), kd=1e4 / n,
               substeps=8, dt=4e-2 / 128)
    a, b = both(sc)
    for _ in range(3):
        a.step()
        b.step()
    assert np.abs(a.positions() - b.positions()).max() < 1e-5
    assert np.abs(a.velocities() - b.velocities()).max() < 1e-3


def test_lanes_with_pins_ground_quadratic_drag_and_float64():
    sc = small(scenes.load("hanging"), n=33, strain_limit=0.0, ground=0.2, friction=0.5,
               spheres=(Sphere((0.0, 0.5, 0.3), 0.25),), substeps=64, dt=1 / 3840)
    a, b = both(sc, real=ti.f64)
    assert a.solver.lanes.W == 8
    for _ in range(20):
        a.step()
        b.step()
    assert np.abs(a.positions() - b.positions()).max() < 1e-9
    pins = np.nonzero(a.top.pinned)[0]
    assert np.array_equal(a.positions()[pins], a.top.rest[pins])


def test_a_grabbed_frame_falls_back_and_the_state_carries_on():
    sc = small(scenes.load("drape"), n=32, size=31 / 32, mass=1024.0, kd=1e4 / 32,
               substeps=8, dt=4e-2 / 128)
    a, b = both(sc)
    for c in (a, b):
        c.step()
        p = c.particle_at(0.5, 0.5)
        c.grab(p)
        c.drag_to(c.positions()[p] + [0.0, 0.1, 0.0])
        c.step()
        c.release()
        c.step()
    assert np.abs(a.positions() - b.positions()).max() < 1e-5


def test_a_grid_without_spring_lists_reports_the_same_stats():
    # drape keeps its springs in the stencil only; with a Provot limit too high to act it
    # needs the lists: the same motion, so the same stats
    sc = small(scenes.load("drape"), n=24, size=23 / 24, mass=576.0, kd=1e4 / 24,
               substeps=8, dt=4e-2 / 128, origin=(-0.5, 0.31, -0.5))
    lists = dataclasses.replace(sc, strain_limit=10.0).validate()
    a, b = Cloth(sc), Cloth(lists)
    assert not a.spring_lists and b.spring_lists
    for _ in range(60):                 # it lands on the ball and stretches
        a.step()
        b.step()
    sa, sb = a.stats(), b.stats()
    assert sa["springs"] == sb["springs"] == a.spring_count
    assert sa["max_strain"] > 1e-3
    for key in ("max_strain", "mean_strain"):
        assert sa[key] == pytest.approx(sb[key], abs=1e-5)
    for key in ("kinetic_energy", "potential_energy"):
        assert sa[key] == pytest.approx(sb[key], rel=1e-4)
