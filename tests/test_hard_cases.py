"""Hard cases: each ends finite and physically sane, or with the clear instability report
(Unstable, exit code 1 on the command line), never with silent NaN; and which of the two is
decided before the run: past the predicted stability limit the report, below it (or with an
A-stable solver) a sane end."""
import dataclasses

import numpy as np
import pytest

import scenes
from cloth import Box, Cloth, Drag, Unstable, grid, stability
from cloth.scene import INTEGRATORS
from cloth.grid import chain
from cloth.script import DragScript
from cloth.passes import SPEED_LIMIT
from helpers import QUIET, small


def outcome(c, frames, script=None, check=None):
    """'unstable' if the run reported it, 'sane' if it ended finite with bounded strain and
    speed; anything else fails the test."""
    try:
        for _ in range(frames):
            if script:
                script.before_frame()
            c.step()
            if check:
                check(c)
    except Unstable as e:
        assert e.frame >= 1 and "at frame" in str(e)
        return "unstable"
    x, v = c.positions(), c.velocities()
    assert np.isfinite(x).all() and np.isfinite(v).all()
    assert np.linalg.norm(v, axis=1).max() < SPEED_LIMIT
    limit = c.params.tear_strain or 1.0
    assert c.spring_strains((0, 1)).max() < max(limit, 1.0) + 1.0, "finite but torn apart"
    return "sane"


def expected(sc, top=None):
    """'unstable' where dt exceeds the solver's predicted limit, else 'sane'."""
    limit = stability.max_stable_dt(grid.grid(sc) if top is None else top, sc)
    return "unstable" if sc.dt > limit else "sane"


def hard_scene(name):
    sc = scenes.load(name)
    if sc.n > 24:
        sc = small(sc, n=24, mass=sc.mass * (24 / sc.n) ** 2)
    return sc


@pytest.mark.parametrize("name", scenes.ORDER)
def test_springs_100_times_stiffer(name):
    sc = hard_scene(name)
    stiff = dataclasses.replace(sc, ks=100 * sc.ks, ks_shear=100 * sc.ks_shear, ks_bend=100 * sc.ks_bend)
    c = Cloth(stiff)
    # the Euler scenes past their limit report it; XPBD's (rip) has none and holds
    assert expected(stiff) == ("sane" if sc.integrator == "xpbd" else "unstable")
    assert outcome(c, 40, DragScript(c, stiff.drags)) == expected(stiff)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("name", scenes.ORDER)
def test_one_step_per_frame(name, integrator):
    sc = dataclasses.replace(hard_scene(name), integrator=integrator, dt=1 / 60, substeps=1)
    c = Cloth(sc)
    # explicit and symplectic Euler blow up (reported); implicit Euler, BDF2 and XPBD hold
    assert outcome(c, 60, DragScript(c, sc.drags)) == expected(sc)


def thrown(**kw):
    base = scenes.load("drape")
    sc = small(base, n=16, mass=256.0, jitter=0.0, **kw)
    c = Cloth(sc)
    c.v.fill(0)
    v = np.zeros((c.capacity, 3), np.float32)
    v[:, 1] = -30.0                                  # 30 m/s straight down
    c.v.from_numpy(v)
    return c


def test_thrown_at_30_m_s_onto_the_ball_nothing_ends_inside():
    c = thrown()
    got = outcome(c, 20, check=lambda c: c.penetration() <= 1e-6 or pytest.fail("inside"))
    assert got == "sane"
    assert (np.linalg.norm(c.positions(), axis=1) >= 0.3 - 1e-6).all()


def test_thrown_at_30_m_s_onto_the_ground_nothing_goes_below():
    c = thrown(spheres=(), ground=-0.5, thickness=0.0)
    assert outcome(c, 20, check=lambda c: c.penetration() <= 1e-6 or pytest.fail("below")) == "sane"
    assert c.positions()[:, 1].min() >= -0.5 - 1e-6


def test_thrown_at_30_m_s_onto_a_thin_box_nothing_tunnels_through():
    board = Box((-1.0, -0.2, -1.0), (1.0, -0.19, 1.0))      # 1 cm thick
    c = thrown(spheres=(), boxes=(board,), thickness=0.0)
    # a step moves 30 / (60 * 53) = 9 mm per substep at first: fast enough to skip 1 cm
    assert outcome(c, 20) == "sane"
    assert c.positions()[:, 1].min() >= -0.19 - 1e-6, "a particle went through the board"


@pytest.mark.parametrize("tear", [0.0, 0.3])
def test_a_particle_yanked_far_and_fast_tears_or_reports_the_blowup(tear):
    # The free edge's middle pulled 4.2 m (up and out, the hand above the floor) in 0.05 s,
    # 85 m/s, from a 1 m sheet pinned along its top: no strain limit can hold that, so without
    # tearing the run reports its blow-up (Provot's pass cannot move the held particle); with
    # tearing the sheet lets go and ends sane. (Pulled down instead, the hand went 2.4 m under
    # the floor, and the piece it tore off, held up by the floor, blew up too.)
    sc = dataclasses.replace(scenes.load("tear"), tear_strain=tear,
                             drags=(Drag(grab=(0.5, 1.0), start=0.0, end=0.05,
                                         offset=(0.0, 3.0, 3.0)),))
    c = Cloth(sc)
    assert outcome(c, 30, DragScript(c, sc.drags)) == ("sane" if tear else "unstable")
    if tear:
        assert c.stats()["torn"] > 0


def test_zero_length_and_nearly_degenerate_springs():
    sc = dataclasses.replace(scenes.load("hanging"), **{**QUIET, "gravity": 9.81, "ks": 50.0,
                                                        "dt": 1 / 1920, "substeps": 32})
    top = chain(4, 1e-9, 0.01)                     # rest lengths of a nanometre
    top.rest[2] = top.rest[1]                      # and two particles on the same spot
    c = Cloth(sc, topology=top)
    # k = ks / L is enormous for these: reported as unstable, never a silent NaN
    assert outcome(c, 30) == expected(sc, top) == "unstable"


def test_a_crumpled_cloth_with_coincident_particles_stays_finite():
    sc = small(scenes.load("hanging"), n=8)
    c = Cloth(sc)
    x = c.positions().copy()
    x[10] = x[11] = x[12]                          # three particles on one spot: zero lengths
    c.x.from_numpy(x)
    assert outcome(c, 30) == "sane"


@pytest.mark.parametrize("mass", [1e-6, 1e6])
def test_extremely_light_and_heavy_cloth(mass):
    sc = small(scenes.load("hanging"), n=12, mass=mass)
    c = Cloth(sc)
    # a 1 mg cloth at the scene's step is past its limit (reported), a 1000 t one is fine
    assert outcome(c, 30) == expected(sc) == ("unstable" if mass < 1 else "sane")
