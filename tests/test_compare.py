"""--compare: copies of one scene side by side, driven by the same input. Identical settings
give identical cloths; a drag on one copy is mirrored (same particle, same target relative to
each copy's placement); a copy that blows up freezes, labelled, and the others go on (exit 0)."""
import dataclasses
import io
import json

import imageio.v2 as imageio
import numpy as np
import pytest

import scenes
from cloth import SceneError
from helpers import small_tear
from ui.compare import CompareFrame, Copies, CopiesDriver, parse


def tear():
    return dataclasses.replace(small_tear(), n=10).validate()


def test_identical_settings_give_identical_cloths():
    cp = Copies(tear(), [["ks=30"], ["ks=30"], ["ks=40"]], log=io.StringIO())
    d = CopiesDriver(cp)
    for _ in range(70):                  # the scripted hand grabs at 0.3 s and tears
        d.before_frame()
        d.step()
    a, b, c = cp.cloths
    assert a.stats()["torn"] > 0
    assert np.array_equal(a.positions(), b.positions())         # bit for bit
    assert np.array_equal(a.velocities(), b.velocities())
    assert c.stats() != a.stats()                                  # and settings matter
    ra, rb, _ = d.rows()
    assert (ra["copy"], rb["copy"], ra["copy_label"]) == (0, 1, "ks=30")
    same = lambda r: {k: v for k, v in r.items() if k not in ("copy", "copy_label")}  # noqa: E731
    assert same(ra) == same(rb)


def test_a_drag_on_one_copy_is_mirrored_to_the_others():
    cp = Copies(tear(), [["ks=30"], ["ks=60"], ["ks=90"]], log=io.StringIO())
    cloths = cp.cloths
    assert cp.offsets[0][0] < cp.offsets[1][0] < cp.offsets[2][0]
    p = cloths[0].particle_at(0.7, 0.8)
    # a ray at copy 2's particle p, in the picture (copy 2 drawn at its offset)
    at = cloths[2].positions()[p] + cp.offsets[2]
    k, q = cp.hit(at + [0.0, 0.0, 3.0], np.array([0.0, 0.0, -1.0]))
    assert (k, q) == (2, p)
    assert cp.apply("grab", particle=q, radius=0.05)
    held = [c.held_ids for c in cloths]
    assert held[0][0] == p and held[0] == held[1] == held[2]
    target = at + [0.1, -0.2, 0.3]                    # where the cursor drags, in the picture
    cp.apply("drag", target=list(target - cp.offsets[k]))
    cp.step()
    for c in cloths:        # each copy's particle p at the same place relative to its copy
        np.testing.assert_allclose(c.positions()[p], target - cp.offsets[k], atol=1e-5)
    # the picture draws each copy at its offset
    fr = CompareFrame(cp)
    fr.update()
    pos = fr.pos.to_numpy()
    for j, (c, off) in enumerate(zip(cloths, cp.offsets)):
        np.testing.assert_allclose(pos[fr.base[j] + p], c.positions()[p] + off, atol=1e-6)


def test_bad_compare_values_are_one_line():
    with pytest.raises(SceneError, match="--compare 'ks': --set expects KEY=VALUE"):
        parse(["ks"], tear())
    with pytest.raises(SceneError, match="unknown parameter 'stiff'"):
        parse(["integrator=xpbd;stiff=3"], tear())
    assert parse(["integrator=xpbd; xpbd_iters=4"], tear()) == [["integrator=xpbd", "xpbd_iters=4"]]


@pytest.mark.parametrize("args,says", [
    (["--compare", "ks"], "expects KEY=VALUE"),
    (["--compare", "n=1"], "out of range"),
    (["--compare", "ks=3", "--bench"], "do not combine"),
])
def test_bad_compare_on_the_command_line_is_exit_2(run_main, tmp_path, args, says):
    r = run_main("--headless", "--out", str(tmp_path / "x.mp4"), *args)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert says in r.stderr


def test_a_copy_that_blows_up_freezes_and_the_others_go_on(run_main, tmp_path):
    out, stats = tmp_path / "cmp.mp4", tmp_path / "cmp.jsonl"
    r = run_main("--headless", "--scene", "hanging", "--set", "n=10", "--set", "strain_limit=0",
                 "--compare", "integrator=explicit_euler", "--compare", "integrator=symplectic_euler",
                 "--frames", "30", "--out", str(out), "--stats", str(stats),
                 "--width", "320", "--height", "160", "--renderer", "software")
    assert r.returncode == 0, r.stderr
    assert "copy 1 (integrator=explicit_euler): unstable" in r.stderr and "frozen" in r.stderr
    rows = [json.loads(x) for x in stats.read_text().splitlines()]
    first = [x["frame"] for x in rows if x["copy"] == 0]
    second = [x["frame"] for x in rows if x["copy"] == 1]
    assert second == list(range(30))                    # the symplectic copy ran every frame
    assert 0 < len(first) < 20 and first == list(range(len(first)))
    assert all(x["finite"] for x in rows)
    assert {x["copy_label"] for x in rows} == {"integrator=explicit_euler", "integrator=symplectic_euler"}
    frames = np.asarray(imageio.mimread(out)).astype(int)
    assert len(frames) == 30
    left, right = frames[:, 40:, :150], frames[:, 40:, 170:]       # below the labels
    # frozen: the left copy's picture no longer changes; the right one still moves
    assert np.abs(left[-1] - left[22]).mean() < 0.5
    assert np.abs(right[-1] - right[22]).mean() > 2 * np.abs(left[-1] - left[22]).mean() + 0.5
