"""The SIMD lane form of symplectic Euler (cloth/solvers/lanes.py) against the scalar one-pass
substep: both call the same physics functions, so they differ only in rounding. Compared where
the springs do work (a pinned cloth that swings and stretches, a cloth folding on the ball), in
float64 so that rounding stays far below what a wrong force would change."""
import dataclasses

import numpy as np
import pytest
import taichi as ti

import scenes
from cloth import Cloth, Sphere, stability
from cloth import model, runtime
from cloth.script import DragScript
from helpers import mesh_problems, small, small_tear


def both(sc, real=ti.f64):
    a, b = Cloth(sc, real=real), Cloth(sc, real=real)
    assert a.solver.lanes is not None
    b.solver.lanes = None               # the scalar `advance`
    b.solver.second_buffer()
    return a, b


def swinging(n):
    """hanging without Provot (the fused paths), at its stable substeps: it swings down from
    horizontal, pinned at two corners, stretching its springs by 10-15 %."""
    sc = small(scenes.load("hanging"), n=n, strain_limit=0.0)
    return sc.with_overrides([f"substeps={stability.stable_substeps(sc)}"])


def run(a, b, frames):
    worst = 0.0
    for _ in range(frames):
        a.step()
        b.step()
        worst = max(worst, float(np.abs(a.positions() - b.positions()).max()))
    return worst


@pytest.mark.parametrize("n", [32, 37])       # 37: rows that do not fill the last lanes
def test_lanes_match_the_scalar_substep_where_springs_work(n):
    a, b = both(swinging(n))
    # both round differently (the lanes sum a particle's springs in another order); the
    # swinging cloth's free edge then grows the difference about 3x a frame from frame 13:
    # 5e-10 m at frame 20 at n = 37, 1.4e-9 since springs are worked out once (push)
    assert run(a, b, 20) < 1e-8
    assert a.spring_strains((0, 1)).max() > 0.05, "the springs never stretched"
    pins = np.nonzero(a.top.pinned)[0]
    assert np.array_equal(a.positions()[pins], a.top.rest[pins])


def test_the_comparison_would_see_a_wrong_spring_force():
    # the same runs with the scalar path's structural springs a tenth softer: the test above
    # must then fail by orders of magnitude
    sc = swinging(32)
    a, b = both(sc)
    b.set_params(dataclasses.replace(sc, ks=0.9 * sc.ks))
    assert run(a, b, 20) > 1e-3


@ti.func
def lift(m, v0, v1, v2):
    """A force only the test below knows: m (0, 3, -2 v2), an upward push and a damper on z."""
    return 0.0 * v0, 3.0 * m + 0.0 * v1, -2.0 * m * v2


def test_a_force_added_once_runs_on_both_paths():
    # Physics.forces: one function that the lanes' sum and the step path's sum both add
    sc = swinging(32)
    a, b = both(sc)
    c = Cloth(sc, real=ti.f64)          # the lanes without it
    for cl in (a, b):
        assert cl.solver.lanes is None or cl.solver.lanes.physics is cl.physics
        cl.physics.forces = (lift,)
    worst = run(a, b, 20)
    assert worst < 1e-8, worst
    for _ in range(20):
        c.step()
    # it acts, on the lanes as well: a path that left it out would differ by centimetres
    assert np.abs(a.positions() - c.positions()).max() > 1e-2
    assert a.positions()[:, 1].mean() > c.positions()[:, 1].mean() + 5e-3


def touching(c, sc):
    """(particles on the ground, particles on a sphere) within the contact margin."""
    x = c.positions().astype(np.float64)
    near = sc.thickness + 1e-4
    ground = int((x[:, 1] < sc.ground + near).sum()) if sc.ground is not None else 0
    ball = sum(int((np.linalg.norm(x - s.center, axis=1) < s.radius + near).sum()) for s in sc.spheres)
    return ground, ball


def test_lanes_match_on_a_cloth_folding_over_the_ball():
    # the cloth starts half a millimetre over the ball: its middle lies on it at once and the
    # rest bends down around it over the 75 ms (strains of 1 % here)
    n = 32
    sc = small(scenes.load("drape"), n=n, size=(n - 1) / n, mass=float(n * n), kd=1e4 / n,
               jitter=0.0, substeps=16, dt=4e-2 / 256, origin=(-0.5, 0.3005, -0.5))
    a, b = both(sc)
    assert run(a, b, 30) < 1e-9
    assert touching(a, sc)[1] >= 10, "the cloth does not lie on the ball"
    assert a.spring_strains((0, 1)).max() > 5e-3, "it did not bend around the ball"
    assert a.penetration() <= 1e-9


def test_lanes_with_pins_and_quadratic_drag_in_float32_before_contact():
    sc = small(scenes.load("hanging"), n=33, strain_limit=0.0, ground=0.2, friction=0.5,
               spheres=(Sphere((0.0, 0.5, 0.3), 0.25),), substeps=64, dt=1 / 3840)
    a, b = both(sc, real=ti.f32)
    assert a.solver.lanes.W == 8        # 33 rows: five to a lane
    # the first 83 ms of the swing, before it reaches the ball (the next test has contact)
    assert run(a, b, 5) < 1e-5
    assert touching(a, sc) == (0, 0)


def test_lanes_match_where_the_cloth_lands_on_the_ground_and_a_ball():
    # 1 cm over the ground with a small ball poking through it: the ball holds particles from
    # the first frame, the sheet slaps onto the ground (friction 0.5) by the second; float64,
    # where the two paths stay within 1e-12 m (float32 rounding, amplified by the impacts,
    # reached 6e-5 m here)
    sc = small(scenes.load("hanging"), n=33, strain_limit=0.0, ground=0.2, friction=0.5,
               spheres=(Sphere((0.0, 0.2, 0.0), 0.06),), substeps=64, dt=1 / 3840,
               origin=(-0.5, 0.21, -0.5))
    a, b = both(sc)
    seen = [0, 0]
    for _ in range(5):
        assert run(a, b, 1) < 1e-9
        seen = [max(s, t) for s, t in zip(seen, touching(a, sc))]
        assert a.penetration() <= 1e-9
    assert seen[0] >= 100 and seen[1] >= 1, f"contacts (ground, ball): {seen}"
    assert a.spring_strains((0, 1)).max() > 0.05


def test_a_grabbed_frame_falls_back_and_the_state_carries_on():
    sc = swinging(32)
    a, b = both(sc)
    for c in (a, b):
        c.step()
        p = c.particle_at(0.5, 1.0)
        c.grab(p)
        c.drag_to(c.positions()[p] + [0.0, 0.1, 0.0])
        c.step()
        c.release()
        c.step()
    assert np.abs(a.positions() - b.positions()).max() < 1e-9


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


def pulled(tear_strain, ground=0.0, integrator="symplectic_euler", xpbd_iters=1):
    """The tear scene at 32 x 32 in float64 with its scripted pull: the lanes (the default)
    and the step-by-step path (lanes=False), frame by frame."""
    sc = dataclasses.replace(small_tear(), tear_strain=tear_strain, ground=ground,
                             integrator=integrator, xpbd_iters=xpbd_iters).validate()
    a, b = Cloth(sc, real=ti.f64), Cloth(sc, real=ti.f64, lanes=False)
    assert a.path().startswith("lanes") and b.path() == "step by step"
    return sc, a, b, DragScript(a, sc.drags), DragScript(b, sc.drags)


@pytest.mark.parametrize("ground,frames,integrator,iters,parallel", [
    (0.0, 45, "symplectic_euler", 1, False), (0.62, 25, "symplectic_euler", 1, False),
    (0.0, 45, "xpbd", 3, False), (0.62, 25, "xpbd", 1, True)])
def test_provot_on_the_lanes_is_the_step_paths_limit(ground, frames, integrator, iters, parallel,
                                                     monkeypatch):
    # the hand pulls past what the limit can hold (pins above, the hand below): Provot's
    # sweeps act every substep from frame 26 on; the lanes visit the springs in the step path's
    # colours and order, so the two stay together to round-off amplified by the pull (1e-11 m
    # after 45 frames). At 0.62 the sheet's lower rows lie on the ground while the hand pulls:
    # contacts come after the limit on both paths (from frame 26 the hand drags the sheet
    # along the ground to strains of 0.7 and friction's stick or slip parts them).
    # XPBD on the lanes: its constraints in the step path's colours too, every spring, with
    # lambda carried over 3 sweeps (a run-time loop in the serial frame kernel), and the
    # substeps as parallel loops (one kernel a substep; its sweeps are unrolled, and 3 of them
    # took a minute and a half to compile, so one here)
    if parallel:
        monkeypatch.setattr(model, "PARALLEL_MIN_LANES", 0)
    sc, a, b, da, db = pulled(0.0, ground, integrator, iters)
    assert a.path() == "lanes x8" + ("" if parallel else " serial")
    strain = []
    for _ in range(frames):
        for c, d in ((a, da), (b, db)):
            d.before_frame()
            c.step()
        assert np.abs(a.positions() - b.positions()).max() < 1e-9
        strain.append((a.stats()["max_strain"], b.stats()["max_strain"]))
    assert max(s for s, _ in strain) > 0.25            # the limit was working (0.1 asked)
    assert all(abs(s - t) < 1e-9 for s, t in strain)
    free = ~a.hand.held.to_numpy()[: a.particle_count].astype(bool)
    assert a.positions()[: a.particle_count][free, 1].min() >= ground - 1e-9
    if ground > 0:
        assert a.positions()[: a.particle_count][free, 1].min() < ground + 0.01   # touching


@pytest.mark.parametrize("integrator", ["symplectic_euler", "xpbd"])
def test_a_rip_on_the_lanes_tears_as_far_as_the_step_path(integrator):
    # after the first tear the two part ways (the split's extra springs are visited after the
    # grid's, not in their colour) and tearing is chaotic; what the lanes must not do is tear
    # much less: here (symplectic Euler) 31 springs against 39, 79 %; at 128^2 in float32 97 %,
    # and 86 % and 101 % under XPBD at 40 and 20 substeps (docs/performance.md); so at least three
    # quarters; the mesh whole, nothing jitters
    sc, a, b, da, db = pulled(small_tear().tear_strain, integrator=integrator)
    first, S = None, a.spring_count      # the grid's springs (a split adds its own after them)
    for f in range(110):
        before = np.abs(a.positions() - b.positions()).max() if first is None else None
        for c, d in ((a, da), (b, db)):
            d.before_frame()
            c.step()
        if first is None and (a.stats()["torn"] or b.stats()["torn"]):
            # up to and through the first tear event: together, the same springs broken
            first = f
            assert before < 1e-9, f"apart before the first tear (frame {f}): {before:.2e} m"
            assert a.stats()["torn"] == b.stats()["torn"]
            assert np.array_equal(a.model.spring_alive.to_numpy()[:S], b.model.spring_alive.to_numpy()[:S])
    assert first is not None
    # the lanes' frame compiled without Taichi's CSE pass (runtime.skips_taichi_cse), its
    # motion the step path's through the first tear
    assert runtime.compile_levels(a.solver.lanes, "frame") == {0}
    ta, tb = a.stats()["torn"], b.stats()["torn"]
    assert tb > 20 and ta >= 0.75 * tb
    assert mesh_problems(a) == []
    assert np.isfinite(a.positions()).all() and np.abs(a.velocities()).max() < 20.0


@pytest.mark.parametrize("integrator,n", [("xpbd", 32), ("symplectic_euler", 36)])
def test_after_a_tear_the_lanes_refresh_what_a_whole_gather_would(integrator, n):
    # a tear event refreshes only the masses a split re-weighed and the extras (Lanes.refresh)
    # instead of gathering the whole grid again: at every event of a rip the lanes' buffers
    # after the refresh must be those a whole gather gives, ghost rows included (36: rows
    # that do not fill the last lanes)
    sc, _ = stability.fit_substeps(small_tear().with_overrides(
        [f"n={n}", f"integrator={integrator}"]), ["n"])
    c = Cloth(sc)
    lanes = c.solver.lanes
    assert lanes.W * lanes.R > n or n == 32
    fields = ("s", "w", "m", "ex_x", "ex_v")
    refresh, events = lanes.refresh, []

    def checked(buf, change):
        refresh(buf, change)
        after = [getattr(lanes, f).to_numpy() for f in fields]
        lanes.gather(buf)
        same = [np.array_equal(a, getattr(lanes, f).to_numpy()) for f, a in zip(fields, after)]
        events.append((len(change.splits), same))
    lanes.refresh = checked
    d = DragScript(c, sc.drags)
    for _ in range(100):
        d.before_frame()
        c.step()
    assert len(events) > 10 and sum(k for k, _ in events) > 20 and c.stats()["torn"] > 20
    bad = [(k, [f for f, ok in zip(fields, same) if not ok]) for k, same in events if not all(same)]
    assert bad == [], f"{len(bad)} of {len(events)} events differ: {bad[:3]}"
    assert mesh_problems(c) == []


def test_a_frame_launched_through_its_compiled_form_is_taichis_call():
    # the lanes launch a frame through runtime.Launcher (its launch context kept, only the
    # arguments that changed set again): on the scripted rip (the hand's vectors change each
    # frame, a tear restarts the frame at a later substep) the state must be the same bits
    # as through Taichi's own call
    sc = small_tear()
    a, b = Cloth(sc), Cloth(sc)
    b.solver.lanes.launch_frame = b.solver.lanes.frame
    da, db = DragScript(a, sc.drags), DragScript(b, sc.drags)
    for _ in range(70):
        for c, d in ((a, da), (b, db)):
            d.before_frame()
            c.step()
        assert np.array_equal(a.positions(), b.positions())
    assert a.solver.lanes.launch_frame.fast > 50
    assert a.stats()["torn"] == b.stats()["torn"] > 10
    assert np.array_equal(a.velocities(), b.velocities())


@ti.data_oriented
class _Sums:
    def __init__(self):
        self.out = ti.field(ti.f64, ())

    @ti.kernel
    def total(self, k: ti.i32, h: ti.f64, v: ti.types.vector(3, ti.f64), twice: ti.template()) -> ti.i32:
        t = ti.cast(k, ti.f64) + h + v[0] * 10.0 + v[1] * 100.0 + v[2] * 1000.0
        if ti.static(twice):
            t *= 2.0
        self.out[None] = t
        return k * 3

    @ti.kernel
    def fill(self, a: ti.types.ndarray()):
        self.out[None] = a[0]


def test_the_launcher_sets_what_changed_and_keys_on_template_values():
    from cloth.runtime import Launcher
    s = _Sums()
    f = Launcher(s, "total")
    for k, h, v, twice in [(1, 0.5, (1, 2, 3), False), (1, 0.5, (1, 2, 3), False),
                           (2, 0.5, (1, 2, 3), False), (2, 0.25, (1, 2, 3), False),
                           (2, 0.25, np.array([3.0, 2, 1]), False), (2, 0.25, (3, 2, 1), True),
                           (1, 0.5, (1, 2, 3), False), (1, 0.5, (1, 2, 4), True)]:
        assert f(k, h, v, twice) == 3 * k
        assert s.out[None] == (k + h + v[0] * 10 + v[1] * 100 + v[2] * 1000) * (2 if twice else 1)
    assert f.fast == 6 and len(f.cache) == 2        # the first call of each `twice` was Taichi's
    g = Launcher(s, "fill")                         # an ndarray: Taichi's own call each time
    g(np.array([7.0]))
    g(np.array([8.0]))
    assert g.plan is None and g.fast == 0 and s.out[None] == 8.0
