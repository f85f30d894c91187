"""Fraying into yarns (tear_model=fray, Metaaphanon et al. 2009; cloth/tearing/fray.py): the
switch of eq. 11, the yarns' topology, the fringe, the picture, and the runs."""
import dataclasses

import numpy as np
import pytest

from conftest import skip_or_fail
import taichi as ti

import scenes
from cloth import Cloth
from cloth.model import Family
from cloth.script import DragScript
from cloth.tearing.fray import BINDING, YARN
from helpers import small
from ui import render, yarns


def fray_scene(n=20, **kw):
    """The fray scene at a test size (substeps kept: a coarser grid is slower to go unstable)."""
    return small(scenes.load("fray"), n=n, **kw)


def middle_spring(c, weft=False):
    """A structural spring in the middle of the sheet, along the warp (i) or the weft (j)."""
    n = c.top.n
    p = (n // 2) * n + n // 2
    q = p + (1 if weft else n)
    a, b = c.top.springs[:, 0], c.top.springs[:, 1]
    return int(np.nonzero((a == min(p, q)) & (b == max(p, q)) & (c.top.family == 0))[0][0])


def totals(c):
    x, v = c.positions().astype(np.float64), c.velocities().astype(np.float64)
    m = c.m.to_numpy()[: len(x)].astype(np.float64)
    return m.sum(), (m[:, None] * v).sum(0), (m[:, None] * x).sum(0) / m.sum()


def test_the_switch_keeps_mass_momentum_and_centre_and_opens_a_gap_of_T_with_the_weave():
    sc = fray_scene(n=12, drags=())
    c = Cloth(sc, real=ti.f64, lanes=False)
    rng = np.random.default_rng(3)
    live = c.live_particles[None]
    v = np.zeros((c.capacity, 3))
    v[:live] = rng.normal(0, 0.3, (live, 3))
    c.v.from_numpy(v)
    before = totals(c)
    t = c.tearing
    c.notify_model_changed(t.cut_springs([middle_spring(c)]))
    assert t.frayed == 12           # fray_radius 1: the 3 x 4 crossings around the spring's ends
    after = totals(c)
    assert after[0] == pytest.approx(before[0], rel=1e-14)
    np.testing.assert_allclose(after[1], before[1], rtol=0, atol=1e-14)
    np.testing.assert_allclose(after[2], before[2], rtol=0, atol=1e-14)
    x = c.positions().astype(np.float64)
    plane = np.cross(sc.axis_u, sc.axis_v)
    warp = np.nonzero(t.converted)[0]
    weft = t.weft[warp]
    gap = x[warp] - x[weft]
    np.testing.assert_allclose(np.linalg.norm(gap, axis=1), sc.yarn_gap, rtol=1e-9)
    i, j = np.divmod(warp, sc.n)
    side = np.sign(gap @ plane) * np.where((i + j) % 2 == 0, 1, -1)
    assert len(set(side.tolist())) == 1          # the sign alternates with (-1)^(i + j)


def ray_at(c, p):
    """A ray from in front of the sheet straight at particle p."""
    x = c.positions().astype(np.float64)[p]
    n = np.cross(c.scene.axis_u, c.scene.axis_v)
    return x + 0.5 * n, -n


def fray_problems(c):
    """The two-layer topology's invariants, as a list of what is broken."""
    t, n = c.tearing, c.top.n
    probs = []
    a, b, L, fam, alive = c.springs()
    S = len(a)
    kind = t.kind[:S]
    conv = t.converted
    cross = t.crossing
    for s in np.nonzero(alive & (kind == YARN))[0]:
        pa, pb = int(a[s]), int(b[s])
        ia, ja = divmod(int(cross[pa]), n)
        ib, jb = divmod(int(cross[pb]), n)
        weft = t.weft_dir[s]
        if (weft and (ia != ib or abs(ja - jb) != 1)) or (not weft and (ja != jb or abs(ia - ib) != 1)):
            probs.append(f"yarn spring {s} does not join consecutive crossings of one thread")
            break
        for p in (pa, pb):
            c0 = int(cross[p])
            if conv[c0] and p != (t.weft[c0] if weft else c0):
                probs.append(f"yarn spring {s} is on the wrong layer's particle {p}")
                break
    for s in np.nonzero(alive & (kind == BINDING))[0]:
        if fam[s] != Family.BIND or t.weft[a[s]] != b[s]:
            probs.append(f"binding {s} does not join a crossing's warp and weft")
            break
    tri = c.tri.to_numpy().reshape(-1, 3)
    live_tri = tri[t.triangle_alive]
    if np.isin(live_tri, np.nonzero(conv)[0]).any():
        probs.append("a live triangle refers to a converted particle")
    warp = np.nonzero(conv)[0]
    both = np.concatenate([warp, t.weft[warp]])
    shear = alive & (fam == Family.SHEAR)
    if np.isin(a[shear], both).any() or np.isin(b[shear], both).any():
        probs.append("a shear spring holds a yarn particle")
    if (c.vt.to_numpy()[both] >= 0).any():
        probs.append("a yarn particle keeps a triangle")
    return probs


def rip(sc, frames, lanes=True, every=None):
    c = Cloth(sc, lanes=lanes)
    d = DragScript(c, sc.drags)
    rows = []
    for f in range(frames):
        d.before_frame()
        c.step()
        if every and f % every == 0:
            rows.append(c.stats())
    return c, rows


@pytest.fixture(scope="module")
def ripped():
    """The fray scene at 24 x 24 (step by step), its rip recorded frame by frame."""
    return rip(fray_scene(n=24), 100, lanes=False, every=1)


def test_the_rip_frays_and_keeps_the_two_layer_topology(ripped):
    c, rows = ripped
    assert rows[-1]["frayed"] > 10
    assert rows[-1]["finite"]
    assert fray_problems(c) == []
    # max_strain is the sheet's and the yarns' stretch (bindings are not strain), under the
    # yarns' breaking strain
    a, b, L, fam, alive = c.springs()
    x = c.positions().astype(np.float64)
    e = np.linalg.norm(x[a] - x[b], axis=1) / L - 1.0
    st = c.stats()
    assert st["max_strain"] == pytest.approx(e[alive & (fam != Family.BIND)].max(), rel=1e-9)
    assert st["max_strain"] < c.scene.yarn_break_strain


def test_the_fringe_grows_with_the_pull(ripped):
    _, rows = ripped
    free = np.array([r["yarn_free_length"] for r in rows])
    assert (np.diff(free) >= 0).all()                  # freed thread is never bound again
    first = int(np.nonzero(free > 0)[0][0])
    assert free[-1] > free[first]                      # longer pull, longer fringe


def test_yarn_particles_hang_past_the_torn_edge(ripped):
    c, _ = ripped
    t = c.tearing
    x = c.positions().astype(np.float64)
    sheet = np.unique(c.tri.to_numpy().reshape(-1, 3)[t.triangle_alive])
    yarn = t.yarn_particles()
    d = np.linalg.norm(x[yarn][:, None] - x[sheet][None], axis=2).min(1)
    assert d.max() > c.scene.spacing        # some thread sticks out of what is left of the sheet


def blue(img):
    """Pixels of the weft's blue (shaded): blue well above red and green."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (b > 1.5 * r + 20) & (b > 1.3 * g + 10)


@pytest.mark.parametrize("renderer", ["software", "ggui"])
def test_rendered_yarns_show_the_weft_colour_at_the_rip(ripped, renderer, tmp_path):
    c, _ = ripped
    fr = render.Frame(c)
    try:
        r = (render.SoftwareRenderer if renderer == "software" else render.GGUIRenderer)(fr, 320, 240)
    except RuntimeError as e:
        skip_or_fail(f"GGUI needs a Vulkan driver: {e}")
    cam = render.make_camera(c.params)
    fr.update()
    img = r.render(cam)
    assert fr.yarns.vertices > 0
    assert blue(img).sum() > 30
    # the same cloth without its yarns: no blue (the checker is green and pink)
    fr.triangle_count = fr.base_triangles
    assert blue(r.render(cam)).sum() == 0


def test_the_whole_cloth_drawn_as_yarns():
    sc = fray_scene(n=10, draw_yarns=1)
    c = Cloth(sc, lanes=False)
    fr = render.Frame(c)
    fr.update()
    # every thread whole: n warp and n weft chains of n particles
    chains, kinds = yarns.thread_chains(c.top, *c.yarn_segments(True))
    assert sorted(len(ch) for ch in chains) == [10] * 20 and sorted(kinds) == [0] * 10 + [1] * 10
    assert fr.yarns.vertices == 20 * (9 * render.YARN_SAMPLES + 1) * render.YARN_SIDES


@pytest.mark.parametrize("integrator,extra", [("symplectic_euler", ()), ("implicit_euler", ()),
                                              ("xpbd", ("dt=0.000833", "substeps=20"))])
def test_no_nan_on_the_scripted_rip(integrator, extra):
    sc = fray_scene(n=16).with_overrides([f"integrator={integrator}", *extra])
    c, _ = rip(sc, 90, lanes=False)
    st = c.stats()
    assert st["finite"] and st["frayed"] > 0


def test_two_runs_are_bit_identical_and_nothing_converted_is_the_plain_cloth():
    sc = fray_scene(n=16)
    c1, _ = rip(sc, 60, lanes=False)
    c2, _ = rip(sc, 60, lanes=False)
    assert c1.stats()["frayed"] > 0
    np.testing.assert_array_equal(c1.positions(), c2.positions())
    # before any spring passes its threshold, fraying and splitting move the cloth alike
    quiet = dataclasses.replace(sc, drags=())
    f, _ = rip(quiet, 20, lanes=False)
    s, _ = rip(dataclasses.replace(quiet, tear_model="split"), 20, lanes=False)
    assert f.stats()["frayed"] == 0
    np.testing.assert_array_equal(f.positions(), s.positions())


def test_running_out_of_slots_warns_once(capsys):
    sc = fray_scene(n=16, tear_capacity=0.05)
    c, _ = rip(sc, 90, lanes=False)
    err = capsys.readouterr().err
    assert err.count("fraying stopped") == 1
    assert c.live_particles[None] <= c.capacity
    assert c.stats()["finite"]


def test_the_hand_grabs_a_thread(ripped):
    c, _ = ripped
    t = c.tearing
    free = [p for p in t.yarn_particles() if c.w.to_numpy()[p] > 0]
    p = int(free[len(free) // 2])
    o, d = ray_at(c, p)
    got = c.pick(o, d)
    assert got in set(t.yarn_particles().tolist())      # a thread, not the sheet behind it
    x = c.positions().astype(np.float64)[got] - o
    assert np.linalg.norm(x - (x @ d) * d) <= max(c.scene.yarn_gap, 0.5 * c.scene.spacing)
    assert c.grab(got)


def test_the_lanes_fray_as_the_step_by_step_path():
    # the SIMD lanes carry the switch: warp particles keep their grid slots (moved by T/2 n,
    # Change.moves), weft particles and re-pointed springs run as extras, bindings too
    sc = fray_scene(n=32, drags=())
    lanes, steps = (Cloth(sc, real=ti.f64, lanes=flag) for flag in (True, False))
    assert lanes.path().startswith("lanes") and steps.path() == "step by step"
    for c in (lanes, steps):
        for _ in range(3):
            c.step()
        c.notify_model_changed(c.tearing.cut_springs([middle_spring(c), middle_spring(c, weft=True)]))
        for _ in range(20):
            c.step()
    assert lanes.tearing.frayed == steps.tearing.frayed >= 12
    np.testing.assert_allclose(lanes.positions(), steps.positions(), rtol=0, atol=1e-8)
    assert fray_problems(lanes) == []
