"""Self-collision (cloth/selfcollision.py, `--set self_collision=1`): the fold scene's layers
stay apart, a flap ripped from the flap scene lands on the sheet instead of passing through it,
runs are bit-identical, and the answer does not depend on the hash's cell size."""
import dataclasses

import numpy as np
import pytest

import scenes
from cloth import Cloth, selfcollision
from cloth.script import DragScript
from helpers import mesh_problems, small_tear


def run(sc, frames, cloth=None):
    c = cloth or Cloth(sc)
    script = DragScript(c, sc.drags)
    for _ in range(frames):
        script.before_frame()
        c.step()
    return c


def closest_non_neighbours(c):
    """The smallest distance between two live particles farther apart in the rest pose than
    the lists' rest filter (brute force, float64), and the thickness."""
    x = c.positions().astype(np.float64)
    rest = c.physics.selfc.rest.to_numpy()[: len(x)].astype(np.float64)
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    r = np.linalg.norm(rest[:, None] - rest[None], axis=2)
    T = c.params.self_gap_target
    far = r > c.physics.selfc.near
    return d[far].min(), T


@pytest.fixture(scope="module")
def folded():
    sc = scenes.load("fold")
    return sc, run(sc, 100)


def test_the_folded_sheet_settles_with_its_layers_apart(folded):
    sc, c = folded
    gap, T = closest_non_neighbours(c)
    assert gap >= 0.5 * T                       # the bound: half the thickness
    st = c.stats()
    assert st["finite"] and st["penetration"] <= 1e-6
    assert st["kinetic_energy"] < 1e-3           # settled
    assert st["self_gap"] == pytest.approx(gap, rel=1e-4)     # the stats row's figure
    # it did fold: some particle lies over another (within T across, at least T/2 above) that
    # is more than 3 T from it in the rest pose: two layers, not one crumpled sheet
    x = c.positions().astype(np.float64)
    rest = c.top.rest
    across = np.linalg.norm((x[:, None] - x[None])[..., [0, 2]], axis=2)
    above = x[:, None, 1] - x[None, :, 1]
    far = np.linalg.norm(rest[:, None] - rest[None], axis=2) > 3 * T
    assert ((across < T) & (above > 0.5 * T) & far).sum() > 50


def test_without_self_collision_the_layers_pass_through_each_other():
    sc = dataclasses.replace(scenes.load("fold"), self_collision=0).validate()
    c = run(sc, 100)
    assert c.physics.selfc is None and not c.features.self_collision
    assert "self_gap" not in c.stats()
    x = c.positions().astype(np.float64)
    rest = c.top.rest
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    far = np.linalg.norm(rest[:, None] - rest[None], axis=2) > selfcollision.BEND_REACH * sc.spacing
    assert d[far].min() < 0.5 * sc.spacing


def test_the_lists_hold_every_pair_within_the_search_radius(folded):
    # the hash finds what a brute-force search of the last rebuild's positions finds
    sc, c = folded
    s = c.physics.selfc
    live = c.live_particles[None]
    xb = s.x_built.to_numpy()[:live].astype(np.float64)
    rest = s.rest.to_numpy()[:live].astype(np.float64)
    d = np.linalg.norm(xb[:, None] - xb[None], axis=2)
    r = np.linalg.norm(rest[:, None] - rest[None], axis=2)
    want = (d < s.radius) & (r > s.near)
    np.fill_diagonal(want, False)
    nbr, count = s.nbr.to_numpy(), s.n_nbr.to_numpy()
    assert s.dropped[None] == 0 and want.sum() > 100        # the folded layers meet
    for p in range(live):
        assert nbr[p, :count[p]].tolist() == np.flatnonzero(want[p]).tolist(), p


def test_a_rerun_is_bit_identical(folded):
    sc, c = folded
    first = c.positions().copy()
    c.reset()
    run(sc, 100, cloth=c)
    assert np.array_equal(c.positions(), first)


def test_the_answer_does_not_depend_on_the_hash_cell(folded, monkeypatch):
    # the lists hold every pair within the search radius, sorted by index, whatever the cell
    sc, c = folded
    monkeypatch.setattr(selfcollision, "CELL_FACTOR", 1.7)
    coarse = run(sc, 100)
    assert coarse.physics.selfc.cell == pytest.approx(1.7 * coarse.physics.selfc.radius)
    assert np.array_equal(coarse.positions(), c.positions())


def flap_ids(c):
    """The particles the flap scene's hand holds (its grab point and those near it)."""
    d = c.params.drags[0]
    p = c.particle_at(*d.grab)
    rest = c.top.rest
    return np.flatnonzero(np.linalg.norm(rest - rest[p], axis=1) <= d.radius)


def sheet_crossings(sc, frames):
    """Run the flap scene and count the flap's particles that go from above the sheet to
    below it: the flap is what the hand lifted over 5 cm, the sheet what stayed under 2 cm;
    a flap particle's side is the sign of its height over the mean height of the sheet's
    particles within 1.5 spacings of it (in x and z), compared frame by frame once the hand has
    carried the flap back over the sheet. Returns (cloth, crossings)."""
    c = Cloth(sc)
    script = DragScript(c, sc.drags)
    xs = []
    for _ in range(frames):
        script.before_frame()
        c.step()
        xs.append(c.positions().astype(np.float64))
    last = len(xs[-1])              # vertex splits add particles as the flap tears out
    xs = np.array([np.vstack([x, np.full((last - len(x), 3), np.nan)]) for x in xs])
    peak = np.nanmax(xs[:, :, 1], 0)
    flap, sheet = np.flatnonzero(peak > 0.05), np.flatnonzero(peak < 0.02)
    back = int(round(sc.drags[-1].end * sc.fps))           # the hand let go over the sheet
    h = 1.5 * sc.size / (sc.n - 1)
    sides = []
    for x in xs[back:]:
        d = np.linalg.norm(x[flap][:, None, [0, 2]] - x[sheet][None, :, [0, 2]], axis=2)
        near = d < h
        under = np.where(near.any(1), (near * x[sheet][None, :, 1]).sum(1) / np.maximum(near.sum(1), 1), np.nan)
        sides.append(np.sign(x[flap, 1] - under))      # nan where no sheet is below (or yet)
    sides = np.array(sides)
    crossed = [(col[np.isfinite(col)][:-1] > 0) & (col[np.isfinite(col)][1:] < 0) for col in sides.T]
    return c, sum(int(k.any()) for k in crossed)


@pytest.mark.parametrize("on", [1, 0])
def test_a_ripped_flap_lands_on_the_sheet_not_through_it(on):
    # the count tells on from off on any CPU (without self-collision the flap can end folded
    # over its hinge, not flat, so its height alone did not)
    sc = dataclasses.replace(scenes.load("flap"), self_collision=on).validate()
    c, crossings = sheet_crossings(sc, 150)
    assert c.tearing.breaks > 20                  # the hand ripped a flap out
    assert not mesh_problems(c)
    assert np.isfinite(c.positions()).all()
    if on:
        assert crossings == 0, f"{crossings} flap particles went through the sheet"
        T = sc.self_gap_target
        y = np.median(c.positions()[flap_ids(c), 1])
        assert y > 0.5 * T, f"the flap lies at {y:.4f} m: in the sheet, not on it"
        gap, _ = closest_non_neighbours(c)
        assert gap >= 0.5 * T
    else:
        # how many go through is chaotic: on this CPU 21 of 26 with the lanes' frame compiled
        # with Taichi's CSE pass (TEARCLOTH_TAICHI_CSE=1; the flap ends folded 5 cm up), 3 as
        # shipped (it ends flat in the sheet); with self-collision on, none on any CPU
        assert crossings >= 1, "no flap particle went through the sheet"


def test_scenes_that_do_not_declare_it_compile_none_of_it():
    c = Cloth(dataclasses.replace(small_tear(), n=8).validate())
    assert not c.features.self_collision and c.physics.selfc is None


def test_a_full_list_keeps_the_nearest_whatever_the_cells_and_says_so_once(monkeypatch, capsys):
    # lists of 6: the fold overflows them; the nearest are kept (ties by index), so the motion
    # still does not depend on the cell size, and the run warns once
    monkeypatch.setattr(selfcollision, "MAX_NEIGHBOURS", 6)
    sc = scenes.load("fold")
    a = run(sc, 60)
    monkeypatch.setattr(selfcollision, "CELL_FACTOR", 1.7)
    b = run(sc, 60)
    assert a.physics.selfc.dropped[None] > 0
    assert a.physics.selfc.dropped[None] == b.physics.selfc.dropped[None]
    assert np.array_equal(a.positions(), b.positions())
    said = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("self-collision:")]
    assert len(said) == 2                       # once for each cloth


@pytest.mark.parametrize("integrator,parallel", [("symplectic_euler", False),
                                                 ("symplectic_euler", True), ("xpbd", False)])
def test_on_the_lanes_the_pass_is_the_step_paths(integrator, parallel, monkeypatch):
    # The fold's collapse amplifies round-off (the lanes and the step path part by 1e-6 m
    # before the layers meet), so both start from one state with the layers in contact: the
    # lanes' cloth at frame 24, copied into a step-path cloth, the lists rebuilt on both. Over
    # the next frames the projection moves particles on both, and the lanes (a frame as one
    # serial kernel, or a parallel launch a substep) give the step path's motion to round-off.
    import taichi as ti
    from cloth import model, runtime
    if parallel:
        monkeypatch.setattr(model, "PARALLEL_MIN_LANES", 0)
    sc = dataclasses.replace(scenes.load("fold"), integrator=integrator).validate()
    a, b = Cloth(sc, real=ti.f64), Cloth(sc, real=ti.f64, lanes=False)
    assert a.path() == "lanes x8" + ("" if parallel else " serial") and b.path() == "step by step"
    run(sc, 24, cloth=a)
    b.state.x.from_numpy(a.state.x.to_numpy())
    b.state.v.from_numpy(a.state.v.to_numpy())
    a.physics.selfc.due[None] = b.physics.selfc.due[None] = 1
    T, moved = sc.self_gap_target, 0
    for _ in range(3):
        a.step()
        b.step()
        assert np.abs(a.positions() - b.positions()).max() < 1e-9
        assert np.abs(a.velocities() - b.velocities()).max() < 1e-6
        s = a.physics.selfc
        moved += int((np.abs(s.dx.to_numpy()[:s.n_act[None]]).max(axis=1) > 0).sum())
        assert a.stats()["self_gap"] == pytest.approx(b.stats()["self_gap"], abs=1e-9)
    assert moved > 20 and a.stats()["self_gap"] < T      # the layers pressed on each other
    # with its self-collision pass the lanes' frame keeps Taichi's CSE (runtime.skips_taichi_cse)
    kernel = "one_substep" if parallel else "frame"
    assert runtime.compile_levels(a.solver.lanes, kernel) == {1}


def test_lists_made_under_another_integrator_are_placed_on_the_lanes_before_use():
    # Each integrator's lanes keep where their listed particles live; lists that XPBD's lanes
    # rebuilt are placed again when symplectic Euler's take over (else it would read other
    # particles' positions). Both cloths go symplectic -> XPBD -> symplectic from one state
    # with the layers in contact; the lanes give the step path's motion to round-off.
    import taichi as ti
    sc = scenes.load("fold")
    a, b = Cloth(sc, real=ti.f64), Cloth(sc, real=ti.f64, lanes=False)
    run(sc, 24, cloth=a)
    a.step()                            # the symplectic lanes place their slots
    b.state.x.from_numpy(a.state.x.to_numpy())
    b.state.v.from_numpy(a.state.v.to_numpy())
    a.physics.selfc.due[None] = b.physics.selfc.due[None] = 1
    epochs = []
    for integrator in ("xpbd", "symplectic_euler", "symplectic_euler"):
        for c in (a, b):
            c.set_params(dataclasses.replace(c.params, integrator=integrator))
            c.step()
        epochs.append(a.physics.selfc.epoch[None])
        assert np.abs(a.positions() - b.positions()).max() < 1e-9
    assert epochs[0] > 0 and a.solver.lanes.at_epoch[None] == epochs[-1]
