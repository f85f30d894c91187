"""Tearing by vertex splitting: the threshold, the mesh after many tears, the picture."""
import dataclasses

import numpy as np
import taichi as ti
import pytest

from conftest import skip_or_fail

import scenes
from cloth import Cloth
from cloth.script import DragScript
from helpers import QUIET, mesh_problems, small, small_tear
from ui import render


def sheet(n=3, **kw):
    """A vertical sheet with no forces, to stretch by hand."""
    base = small_tear()
    return small(base, n=n, pinned_edges=(), drags=(), ground=None, dt=1e-9, substeps=1,
                 **{**QUIET, "ks": 10.0, "ks_shear": 1.0, **kw})


@pytest.mark.parametrize("stretch,breaks", [(0.29, False), (0.31, True)])
def test_a_spring_breaks_just_above_the_threshold_and_not_below(stretch, breaks):
    sc = sheet(tear_strain=0.3)
    c = Cloth(sc)
    h = sc.spacing
    p = c.particle_at(0, 0)
    c.x[p] = c.x[p] - np.array(sc.axis_u) * stretch * h     # (0,0)-(1,0) now at this strain
    c.step()
    assert (c.live_particles[None] > 9) == breaks
    assert (c.stats()["torn"] > 0) == breaks
    assert mesh_problems(c) == []


def test_a_seeded_storm_of_tears_keeps_the_mesh_sound():
    sc = sheet(n=14, tear_strain=0.3, tear_capacity=1.0)
    c = Cloth(sc)
    t = c.tearing
    rng = np.random.default_rng(7)
    x = c.x.to_numpy() + rng.normal(0, 0.2 * sc.spacing, (c.capacity, 3)).astype(np.float32)
    v = c.v.to_numpy()
    t.held = set()
    mass0 = t.mass.sum()
    splits = 0
    for _ in range(300):
        s = int(rng.integers(0, c.spring_count))
        if t.alive[s] and t.family[s] != 2 and t.room():
            splits += t.break_spring(s, x, v)
    t.push(x, v)
    assert splits > 60
    assert mesh_problems(c) == []
    assert c.live_particles[None] <= c.capacity
    assert t.mass[: t.count].sum() == pytest.approx(mass0, rel=1e-12)
    assert np.isclose(c.m.to_numpy()[: t.count].sum(), mass0, rtol=1e-5)
    c.set_params(dataclasses.replace(sc, gravity=9.81, dt=1 / 60 / 40, substeps=40))
    for _ in range(10):
        c.step()
    assert c.stats()["finite"]
    assert mesh_problems(c) == []


def storm(check_all, seed=3):
    """A seeded storm of 300 splits on a 14 x 14 sheet, the hand holding a random dozen
    particles that change every 20 breaks and letting go halfway (a vertex skipped while held
    must be fixed once free); check_all: fix_bowties checks every vertex a cut touched, as
    before the suspects set. Returns the mesh after it and the suspects-invariant violations."""
    c = Cloth(sheet(n=14, tear_strain=0.3, tear_capacity=1.0))
    t = c.tearing
    if check_all:           # every affected vertex a suspect: the old, exhaustive rule
        separate = t.separate

        def separate_all(u, groups, x, v, far_side=lambda q: False):
            affected = separate(u, groups, x, v, far_side)
            t.suspects.update(affected)
            return affected
        t.separate = separate_all
    rng = np.random.default_rng(seed)
    x = c.x.to_numpy() + rng.normal(0, 0.2 * c.scene.spacing, (c.capacity, 3)).astype(np.float32)
    v = c.v.to_numpy()
    missed = 0
    for k in range(300):
        t.held = set(rng.integers(0, c.particle_count, 12).tolist()) if k < 150 and k % 20 == 0 \
            else (set() if k == 150 else t.held)
        s = int(rng.integers(0, t.springs))
        if t.alive[s] and t.family[s] != 2 and t.room():
            t.break_spring(s, x, v)
        # no vertex outside the suspects has two fans (those inside are pinned or held)
        missed += sum(len(t.fans(q)) > 1 for q in range(t.count) if q not in t.suspects)
    return {"tri": t.tri.copy(), "vt": t.vt.copy(), "ends": t.ends[: t.springs].copy(),
            "alive": t.alive[: t.springs].copy(), "mass": t.mass.copy(), "count": t.count}, missed


def test_checking_only_the_suspects_fixes_every_bowtie_an_exhaustive_check_would():
    # fix_bowties runs fans() only on vertices a separation can change (split.py, separate)
    fast, missed = storm(check_all=False)
    full, _ = storm(check_all=True)
    assert missed == 0
    assert fast["count"] > 196 + 60
    for key in fast:
        assert np.array_equal(fast[key], full[key]), key


def test_the_tear_scene_tears_under_its_scripted_drag():
    sc = small_tear()
    c = Cloth(sc)
    script = DragScript(c, sc.drags)
    torn = []
    for _ in range(110):
        script.before_frame()
        c.step()
        torn.append(c.stats()["torn"])
    assert torn[20] == 0 and torn[-1] > 10
    assert all(b >= a for a, b in zip(torn, torn[1:]))        # torn springs only accumulate
    assert mesh_problems(c) == []
    assert c.stats()["finite"]
    pinned = np.nonzero(c.top.pinned)[0]
    assert np.array_equal(c.positions()[pinned], c.top.rest[pinned].astype(np.float32))


def test_when_spare_slots_run_out_tearing_stops_once_and_the_run_goes_on(capsys):
    sc = dataclasses.replace(small_tear(), tear_capacity=0.005).validate()
    c = Cloth(sc)
    script = DragScript(c, sc.drags)
    for _ in range(110):
        script.before_frame()
        c.step()
    err = capsys.readouterr().err
    assert err.count("tearing stopped") == 1
    assert c.capacity - c.tearing.reserve <= c.live_particles[None] <= c.capacity
    assert c.stats()["finite"] and mesh_problems(c) == []


def test_a_scene_without_tearing_has_no_tearing_work():
    c = Cloth(scenes.load("hanging"))
    assert not c.features.tearing and c.tearing is None
    assert c.capacity == c.particle_count


def cut_across(c, row):
    """Split every particle of grid row `row` with a vertical-normal plane (a horizontal cut),
    then move everything below the cut 6 cm down."""
    t = c.tearing
    x, v = c.x.to_numpy(), c.v.to_numpy()
    t.held = set()
    n = c.scene.n
    for i in range(n):
        p = c.particle_at(i / (n - 1), row / (n - 1))
        t.split(p, np.array([0.0, 1.0, 0.0]), x, v)
    t.push(x, v)
    below = np.zeros(c.live_particles[None], bool)
    tri = c.tri.to_numpy().reshape(-1, 3)
    cent = x[tri].mean(1)
    low = tri[cent[:, 1] < x[c.particle_at(0.5, row / (n - 1))][1]]
    below[np.unique(low)] = True
    x[: len(below)][below] -= np.array([0.0, 0.06, 0.0], np.float32)
    c.x.from_numpy(x)


@pytest.mark.parametrize("which", ["software", "ggui"])
def test_background_shows_through_a_tear(which):
    sc = small(small_tear(), n=16, ground=None, drags=())
    c = Cloth(sc)
    fr = render.Frame(c)
    fr.update()
    try:
        r = (render.SoftwareRenderer if which == "software" else render.GGUIRenderer)(fr, 200, 150)
    except RuntimeError as e:
        skip_or_fail(f"GGUI needs a Vulkan driver: {e}")
    cam = render.make_camera(sc)
    whole = r.render(cam)
    cut_across(c, 8)
    assert mesh_problems(c) == []
    fr.update()
    torn = r.render(cam)
    bg = np.array(render.BACKGROUND) * 255
    is_bg = lambda img: np.abs(img.astype(float) - bg).sum(-1) < 20  # noqa: E731
    opened = is_bg(torn) & ~is_bg(whole)          # background where cloth was
    rows = np.nonzero(opened.sum(1) > 40)[0]
    assert len(rows) >= 3, "no band of background through the cut"
    cloth_rows = np.nonzero((~is_bg(torn)).sum(1) > 40)[0]
    assert cloth_rows.min() < rows.min() and cloth_rows.max() > rows.max()   # cloth both sides


def test_tearing_on_with_nothing_tearing_moves_the_cloth_as_tearing_off_to_round_off():
    # until the first tear a tearable grid gathers its forces from the grid stencil, the same
    # arithmetic as a cloth that cannot tear; after it, from the spring lists tearing edits.
    # The two frames are different kernels, compiled without Taichi's CSE pass
    # (runtime.skips_taichi_cse), and LLVM's fast-math orders their sums differently: float64,
    # where they part by 2e-15 m and 2e-12 m/s over these 20 frames (float32: 9e-7 m)
    base = small(small_tear(), n=16, drags=())
    off = Cloth(dataclasses.replace(base, tear_strain=0.0).validate(), real=ti.f64)
    idle = Cloth(dataclasses.replace(base, tear_strain=5.0).validate(), real=ti.f64)   # never reached
    assert off.solver.lanes is not None and idle.solver.lanes is not None
    for _ in range(20):
        off.step()
        idle.step()
    assert idle.tearing.breaks == 0
    assert np.abs(off.positions() - idle.positions()).max() < 1e-12
    assert np.abs(off.velocities() - idle.velocities()).max() < 1e-9


def in_plane_k_over_m(c):
    """Each live particle's sum of in-plane k (its springs' shares) over its mass (1/s^2)."""
    from cloth.physics import stiffness_np
    a, b, L, fam, alive = c.springs()
    k = stiffness_np((c.scene.ks, c.scene.ks_shear, c.scene.ks_bend), fam, L,
                     c.features.membrane) * c.model.shares()
    on = alive & (fam != 2)
    K = np.zeros(c.live_particles[None])
    np.add.at(K, a[on], k[on])
    np.add.at(K, b[on], k[on])
    return K / c.model.m.to_numpy()[: len(K)]


def test_a_cut_does_not_make_the_cloth_jitter():
    """Vertex splits keep each particle's k/m (so its stable step): the twins on a torn edge
    share its k and kd, and a vertex's pieces share its mass as they share its stiffness.
    With equal masses and twins at full k, a cut across the tear scene's sheet left corner
    pieces at 1/8 of the mass and the cut jittered at 25 m/s within a frame."""
    sc = dataclasses.replace(small_tear(), drags=())
    c = Cloth(sc)
    for _ in range(5):
        c.step()
    before = in_plane_k_over_m(c).max()
    centre = c.positions()[c.particle_at(0.5, 0.5)].astype(float)
    broken = c.cut(centre + (0.0, 0.0, 2.0), (0.0, 0.0, -1.0), 0.08)    # the app's cut tool
    assert broken >= 20 and c.live_particles[None] >= c.particle_count + 20
    # within the little mass a piece with no in-plane spring keeps (split.share_mass)
    assert in_plane_k_over_m(c).max() <= before * 1.05
    for _ in range(2):
        c.step()
        # gravity alone gives 0.16 m/s a frame; the jitter gave 25 m/s
        assert np.abs(c.velocities()).max() < 1.0
    assert abs(float(c.model.m.to_numpy()[: c.live_particles[None]].sum()) - sc.mass) < 1e-5


def test_an_euler_solver_made_after_a_tear_takes_the_torn_cloth_over():
    """Switching the integrator builds the new solver then; on the lanes it must start from
    the topology as torn (cut springs masked, copies and their springs beside the grid), not
    as built: the same motion as a cloth that was cut under symplectic Euler all along."""
    sc = dataclasses.replace(small_tear(), drags=())
    a, b = Cloth(dataclasses.replace(sc, integrator="xpbd")), Cloth(sc)
    for c in (a, b):
        centre = c.positions()[c.particle_at(0.5, 0.5)].astype(float)
        assert c.cut(centre + (0.0, 0.0, 2.0), (0.0, 0.0, -1.0), 0.08) >= 20
    a.set_params(sc)                        # xpbd -> symplectic Euler: built now
    assert a.path().startswith("lanes")
    for _ in range(10):
        a.step()
        b.step()
    assert a.live_particles[None] == b.live_particles[None]
    assert np.abs(a.positions() - b.positions()).max() < 1e-5


def test_a_tears_field_writes_leave_the_fields_as_a_full_write_would():
    # a tear writes only the rows it touched (write_changes); the fields must then hold
    # exactly what copying every mirror whole (write_fields) gives
    sc = small(small_tear(), n=16)
    c = Cloth(sc)
    script = DragScript(c, sc.drags)
    for _ in range(80):
        script.before_frame()
        c.step()
    assert c.tearing.breaks > 10
    fields = ("m", "w", "tri", "vt", "adj", "spring_a", "spring_b", "spring_L", "spring_family",
              "spring_alive", "spring_share", "base_color")
    got = {f: getattr(c.model, f).to_numpy() for f in fields}
    c.tearing.write_fields()
    for f in fields:
        assert np.array_equal(got[f], getattr(c.model, f).to_numpy()), f
    assert mesh_problems(c) == []


def test_the_cut_after_a_split_finds_the_springs_one_by_one_checks_would():
    # invalid() tests every spring around a split at once; valid() one at a time (the
    # reference, also used by mesh_problems): on a mesh cut but not yet tidied they agree
    sc = sheet(n=8, tear_strain=0.3, ks_shear=1.0, ks_bend=0.01)
    c = Cloth(sc)
    t = c.tearing
    x, v = c.x.to_numpy(), c.v.to_numpy()
    t.held = set()
    u = c.particle_at(0.5, 0.5)
    t.separate(u, [t.tris_of(u)[:3]], x, v)          # a copy takes part of the fan
    structural = [s for s in range(t.springs) if t.alive[s] and t.family[s] == 0
                  and u in t.ends[s]]
    t.cut(structural[0])                              # bend springs through it lose their path
    live = [s for s in range(t.springs) if t.alive[s]]
    slow = [s for s in live if not t.valid(s)]
    assert any(t.family[s] == 2 for s in slow) and any(t.family[s] != 2 for s in slow)
    assert sorted(t.invalid(live)) == sorted(slow)
