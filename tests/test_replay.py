"""Input recording and replay without a window: the same events at the same frames give the
same motion, bit for bit, through resets and parameter changes."""
import numpy as np

import scenes
from cloth.session import Replay, Session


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
    sc = scenes.load("tear")
    live = Session(sc, record=True, loader=scenes.load)
    want = drive(live)
    path = tmp_path / "input.jsonl"
    live.save(path)
    head, events = Session.read(path)
    assert head["frames"] == 60 and head["scene"] == "tear"
    assert {e["type"] for e in events} >= {"grab", "drag", "set", "release", "reset"}

    again = Session(sc, seed=head["seed"], interactive=head["interactive"], loader=scenes.load)
    play = Replay(again, events)
    for k in range(60):
        play.before_frame()
        again.step()
        assert np.array_equal(again.cloth.positions(), want[k]), f"frame {k} differs"
    assert again.cloth.params.ks == scenes.load("tear").ks == 930.0   # the reset restored it


def test_a_run_without_events_differs_so_the_test_can_fail():
    sc = scenes.load("tear")
    live = Session(sc, record=True, loader=scenes.load)
    want = drive(live)
    plain = Session(sc, loader=scenes.load)
    for _ in range(30):
        plain.step()
    assert not np.array_equal(plain.cloth.positions(), want[29])


def test_a_reset_or_scene_switch_frees_the_cloth_it_replaces_at_once():
    # left to the garbage collector, the old cloth's fields went at some later collection,
    # and freeing a field tree makes Taichi compile the live kernels again: a stall of about
    # a second in the middle of the next drag. The session frees it when it replaces it.
    import gc
    s = Session(scenes.load("hanging"), loader=scenes.load)
    old = s.cloth
    s.step()
    s.apply("scene", name="tear")
    assert old.groups == [] and s.cloth is not old
    s.step()
    before = s.cloth
    s.apply("reset")
    assert before.groups == []
    gc.collect()                     # nothing left for the collector to free
    s.step()
    assert s.cloth.stats()["finite"]
