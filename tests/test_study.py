"""The study's measuring, validated on the closed-form spring."""
import pytest

from bench import study


def test_spring_errors_shrink_at_first_order_and_explicit_blows_up_at_large_steps():
    sc = study.spring_scene()
    ref, _, _, _ = study.reference(sc, False, lambda s: None)
    errs = {}
    for k in (16, 32, 64):
        r = study.run(sc, "symplectic_euler", k, False)
        errs[k] = max(study.rms(r["snaps"][t], ref[t]) for t in study.TIMES) / sc.size
    assert errs[16] / errs[32] == pytest.approx(2, rel=0.15)       # order 1
    assert errs[32] / errs[64] == pytest.approx(2, rel=0.15)
    big = study.run(sc, "explicit_euler", 1, False)
    assert big["energy_drift"] > 1.0                                 # energy grows
    small = study.run(sc, "symplectic_euler", 1, False)
    assert abs(small["energy_drift"]) < 0.1


def test_reference_checks_itself_on_a_cloth():
    sc = study.hanging(6)
    snaps, k, change, ke = study.reference(sc, True, lambda s: None, k_min=64)
    assert ke > 0                    # the cloth still swings at 0.5 s: a damping yardstick
    assert k >= 128 and change < 1e-3
    assert set(snaps) == set(study.TIMES)


def test_the_damped_springs_closed_form_gives_each_scheme_its_order():
    # the closed form the damped orders are measured against: first order for symplectic
    # Euler, second for BDF2 (which treats the damper implicitly at second order); a wrong
    # decay or frequency in the formula would floor both errors and flatten the slopes
    got = study.damped_orders(lambda s: None, names=("symplectic_euler", "bdf2"))
    assert got["symplectic_euler"]["order"] == pytest.approx(1.0, abs=0.1)
    assert got["bdf2"]["order"] == pytest.approx(2.0, abs=0.1)


@pytest.mark.parametrize("integrator", ["explicit_euler", "bdf2", "bridson", "xpbd"])
def test_a_pooled_cloth_reruns_as_a_new_one(integrator):
    # the study hands one cloth back for every step of a sweep (study.pooled): reset, at the
    # new step, after a blow-up (explicit Euler at 1 substep) or a solver's history (BDF2's
    # last step, Bridson's start for CG, XPBD's multipliers), it must run bit for bit as a
    # cloth built for that step
    import numpy as np
    sc = study.hanging(6)
    with study.pooled():
        first = study.run(sc, integrator, 1, True, timed=False)
        again = study.run(sc, integrator, 64, True, timed=False)
        assert len(study._pool) == 1
    fresh = study.run(sc, integrator, 64, True, timed=False)
    if integrator in ("explicit_euler", "bdf2"):     # the first blew up, the other ran
        assert (integrator == "explicit_euler") == (first is None)
    for t in study.TIMES:
        assert np.array_equal(again["snaps"][t], fresh["snaps"][t])
    assert again["kinetic_energy"] == fresh["kinetic_energy"]


def test_a_pooled_spring_starts_stretched_again():
    # the one-spring case is a chain with its end pulled to 1.1 m after each build or reset
    import numpy as np
    sc = study.spring_scene()
    with study.pooled():
        study.run(sc, "symplectic_euler", 4, False, timed=False)
        again = study.run(sc, "symplectic_euler", 16, False, timed=False)
    fresh = study.run(sc, "symplectic_euler", 16, False, timed=False)
    for t in study.TIMES:
        assert np.array_equal(again["snaps"][t], fresh["snaps"][t])
        assert np.abs(again["snaps"][t] - study.exact_spring(t)).max() < 0.01
