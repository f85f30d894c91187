"""Input recording and replay without a window: the same events at the same frames give the
same motion, bit for bit, through resets and parameter changes."""
import numpy as np

import scenes
from cloth.session import Replay, Session
from helpers import small_tear


def load(name):
    """scenes.load, with the tear scene on the tests' small grid (helpers.small_tear)."""
    return small_tear() if name == "tear" else scenes.load(name)


def drive(session):
    """A scripted 'user': grab, drag, change a parameter, release, reset, drag again."""
    c = session.cloth
    rows = []
    for k in range(60):
        if k == 5:
            p = c.particle_at(0.7, 1.0)
            session.apply("grab", particle=p, radius=0.05)
            anchor = c.positions()[p].astype(float)
        if 5 < k < 35:
            session.apply("drag", target=(anchor + [0.0, -0.02 * (k - 5), 0.02 * (k - 5)]).tolist())
        if k == 20:
            session.apply("set", values={"ks": 800.0, "wind": [2.0, 0.0, 1.0]})
        if k == 35:
            session.apply("release", velocity=[0.0, 1.0, 0.0])
        if k == 45:
            session.apply("reset")
            c = session.cloth
        session.step()
        rows.append(session.cloth.positions().copy())
    return rows


def test_replay_reproduces_the_live_run(tmp_path):
    sc = load("tear")
    live = Session(sc, record=True, loader=load)
    want = drive(live)
    path = tmp_path / "input.jsonl"
    live.save(path)
    head, events = Session.read(path)
    assert head["frames"] == 60 and head["scene"] == "tear"
    assert {e["type"] for e in events} >= {"grab", "drag", "set", "release", "reset"}

    again = Session(sc, seed=head["seed"], interactive=head["interactive"], loader=load)
    play = Replay(again, events)
    for k in range(60):
        play.before_frame()
        again.step()
        assert np.array_equal(again.cloth.positions(), want[k]), f"frame {k} differs"
    assert again.cloth.params.ks == scenes.load("tear").ks == 930.0   # the reset restored it


def test_a_run_without_events_differs_so_the_test_can_fail():
    sc = load("tear")
    live = Session(sc, record=True, loader=load)
    want = drive(live)
    plain = Session(sc, loader=load)
    for _ in range(30):
        plain.step()
    assert not np.array_equal(plain.cloth.positions(), want[29])


def pull(session, frames):
    """Grab the bottom edge near a corner and pull it down and out; each frame's state."""
    c, rows = session.cloth, []
    for k in range(frames):
        if k == 3:
            p = c.particle_at(0.7, 1.0)
            session.apply("grab", particle=p, radius=0.05)
            anchor = c.positions()[p].astype(float)
        if k > 3:
            session.apply("drag", target=(anchor + [0.0, -0.03 * (k - 3), 0.03 * (k - 3)]).tolist())
        session.step()
        rows.append((c.positions().copy(), c.velocities().copy(), c.stats()))
    return rows


def test_a_scene_switch_frees_the_old_cloth_and_a_reset_restarts_the_same_one():
    # left to the garbage collector, the old cloth's fields went at some later collection,
    # and freeing a field tree makes Taichi compile the live kernels again: a stall of about
    # a second in the middle of the next drag. The session frees it when it replaces it.
    import gc
    s = Session(scenes.load("hanging"), loader=load)
    old = s.cloth
    s.step()
    s.apply("scene", name="tear")
    assert old.groups == [] and s.cloth is not old
    gc.collect()                     # nothing left for the collector to free
    c = s.cloth
    assert pull(s, 30)[-1][2]["torn"] > 0
    s.apply("set", values={"integrator": "xpbd", "ks": 800.0, "wind": [2.0, 0.0, 1.0]})
    s.step()
    # a reset keeps the cloth and its compiled kernels (a new one compiles its own, seconds
    # on this scene) and runs from the scene's start as a new cloth does, bit for bit
    s.apply("reset")
    assert s.cloth is c and c.stats()["torn"] == 0 and c.params.integrator == "symplectic_euler"
    again = pull(s, 30)
    fresh = pull(Session(load("tear"), loader=load), 30)
    assert again[-1][2]["torn"] > 0
    for k, (a, b) in enumerate(zip(again, fresh)):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2], k


def test_a_reset_after_a_blow_up_starts_clean():
    # 37 rows in lanes of 6: padding rows the gather never writes; a blow-up's NaN left there
    # would reach the reset cloth through a masked spring term (0 * NaN)
    sc = scenes.load("hanging").with_overrides(["n=37"])
    s = Session(sc, loader=load)
    s.step()
    s.cloth.solver.lanes.s.fill(float("nan"))          # what a blow-up leaves in the buffers
    s.apply("reset")
    fresh = Session(sc, loader=load)
    for _ in range(5):
        s.step()
        fresh.step()
    assert np.array_equal(s.cloth.positions(), fresh.cloth.positions())


def test_switching_self_collision_builds_a_new_cloth_and_replays(tmp_path):
    # self-collision is compiled in or out, so the panel's switch (a "set" event) builds a new
    # cloth with it, from the scene's start; a reset keeps the switch; the replay does the same
    sc = scenes.load("hanging")
    live = Session(sc, record=True, loader=load)
    first = live.cloth
    assert first.physics.selfc is None
    for _ in range(5):
        live.step()
    live.apply("set", values={"self_collision": 1, "ks": 900.0})
    on = live.cloth
    assert on is not first and first.groups == []           # the old cloth freed
    assert on.physics.selfc is not None and on.params.ks == 900.0
    assert on.stats()["frame"] == 0 and "self_gap" in on.stats()
    rows = []
    for k in range(12):
        if k == 8:
            live.apply("reset")
        live.step()
        rows.append(live.cloth.positions().copy())
    assert live.cloth is on and on.physics.selfc is not None    # the reset kept it on
    path = tmp_path / "input.jsonl"
    live.save(path)
    head, events = Session.read(path)
    again = Session(sc, loader=load)
    play = Replay(again, events)
    for _ in range(5):
        play.before_frame()
        again.step()
    for k in range(12):
        play.before_frame()
        again.step()
        assert np.array_equal(again.cloth.positions(), rows[k]), f"frame {k} differs"
    assert again.cloth.physics.selfc is not None
