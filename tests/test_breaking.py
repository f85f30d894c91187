"""tear_model=break: overstrained springs vanish, nothing splits (the JavaScript demo's tearing).
The mesh stays sound (every drawn triangle on live particles and live springs), the mass and
the particle count stay what they were, the state stays finite, and the scripted rip tears."""
import dataclasses

import numpy as np
import pytest

import scenes
from cloth import Cloth
from cloth.model import Family
from cloth.script import DragScript
from ui import render


def rip(model, frames=80, n=12):
    sc = dataclasses.replace(scenes.load("tear"), n=n, tear_model=model).validate()
    c = Cloth(sc)
    script = DragScript(c, sc.drags)
    for _ in range(frames):
        script.before_frame()
        c.step()
    return c


@pytest.fixture(scope="module")
def broken():
    return rip("break")


def test_the_rip_tears_by_breaking_without_adding_particles(broken):
    c = broken
    st = c.stats()
    assert st["torn"] > 10 and st["finite"]
    assert st["particles"] == 12 * 12                  # nothing split
    m = c.m.to_numpy()
    assert m[:144].sum() == pytest.approx(0.4, rel=1e-6) and (m[144:] == 0).all()
    a, b, L, fam, alive = c.springs()
    assert len(a) == c.spring_count                    # no spring added either
    assert (~alive).sum() >= st["torn"]                # and the bend springs across the gap
    split = rip("split")
    assert split.stats()["particles"] > 144            # vertex splitting adds copies


def test_every_drawn_triangle_has_live_corners_and_live_edges(broken):
    c = broken
    t = c.tearing
    tri, drawn = render.cloth_triangles(c)
    a, b, _, fam, alive = c.springs()
    live = {tuple(sorted(e)) for e in zip(a[alive], b[alive])}
    assert 0 < (~drawn).sum() < len(tri)
    for tr in tri[drawn]:
        assert (tr < c.live_particles[None]).all()
        assert all(tuple(sorted((int(tr[i]), int(tr[(i + 1) % 3])))) in live for i in range(3))
    for tr in tri[~drawn]:         # a dropped triangle lost an edge
        assert not all(tuple(sorted((int(tr[i]), int(tr[(i + 1) % 3])))) in live for i in range(3))
    # the renderers' index buffer draws dropped triangles as points
    fr = render.Frame(c)
    idx = fr.idx.to_numpy()[: 3 * c.triangle_count].reshape(-1, 3)
    assert (idx[~drawn] == idx[~drawn][:, :1]).all() and (idx[drawn] == tri[drawn]).all()
    # triangle lists hold exactly the live triangles; spring lists exactly the live springs, packed
    vt, adj = c.vt.to_numpy(), c.adj.to_numpy()
    for u in range(c.live_particles[None]):
        assert set(vt[u][vt[u] >= 0]) == set(np.nonzero(drawn & (tri == u).any(1))[0])
        row = adj[u]
        k = int((row >= 0).sum())
        assert (row[:k] >= 0).all() and (row[k:] < 0).all()
        want = {2 * s for s in np.nonzero(alive & (a == u))[0]} | \
               {2 * s + 1 for s in np.nonzero(alive & (b == u))[0]}
        assert set(row[:k]) == want
    # a bend spring lives only while both structural springs across its middle do
    bend = np.nonzero(fam == Family.BEND)[0]
    pair_alive = np.where(t.bend_pair >= 0, alive[np.maximum(t.bend_pair, 0)], True).all(1)
    assert (alive[bend] == pair_alive).all() and (~pair_alive).any()


def test_the_cut_tool_breaks_springs_under_the_cursor():
    sc = dataclasses.replace(scenes.load("tear"), n=12, tear_model="break").validate()
    c = Cloth(sc)
    c.step()
    before = c.springs()[4].sum()
    origin = np.array([0.0, 1.1, 2.0])
    broke = c.cut(origin, np.array([0.0, 0.0, -1.0]), 0.1)
    assert broke > 0 and c.stats()["torn"] == broke
    assert c.springs()[4].sum() < before - broke + 1   # (bend springs may go with them)
    assert c.cut(np.array([5.0, 5.0, 2.0]), np.array([0.0, 0.0, -1.0]), 0.1) == 0   # a miss
