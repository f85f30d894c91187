"""Yarn tubes: the curves pass through the particles, are centripetal Catmull-Rom (no loop at a
sharp turn with unequal spacing), the tubes are round, untwisted, wound outward, and never join
two chains. Vertex layout (ui/yarns.py): rings chain after chain, vertex (ring r, side j) is
j * rings + r."""
import numpy as np
import pytest

from ui import yarns
from ui.yarns import YarnMesh

COLORS = np.array([[0.9, 0.2, 0.1], [0.1, 0.3, 0.9]])
S, SIDES, RADIUS = 4, 6, 0.01


def wavy():
    """Three chains through a bumpy point cloud, one of them in scrambled particle order."""
    rng = np.random.default_rng(1)
    x = rng.normal(scale=0.05, size=(40, 3))
    x[:, 0] += np.arange(40) * 0.1
    x[:, 1] += np.sin(np.arange(40))
    chains = [np.arange(0, 12), rng.permutation(np.arange(12, 38))[:9], np.array([38, 39])]
    return x, chains, [0, 1, 1]


def rings(mesh, pos):
    """(sides, rings, 3) view of the vertices, and each ring's centre."""
    p = pos.reshape(mesh.sides, -1, 3)
    return p, p.mean(0)


def offsets(chains, samples=S):
    """Index of each chain's first ring."""
    return np.cumsum([0] + [(len(c) - 1) * samples + 1 for c in chains])


def pyramid(p, t):
    """Barry-Goldman's pyramid for the centripetal knots of four points, straight from the
    definition (Yuksel et al. 2011, eq. 2), at knot value t in [t1, t2]."""
    k = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1) ** 0.5)])
    lerp = lambda a, b, i, j: ((k[j] - t) * a + (t - k[i]) * b) / (k[j] - k[i])  # noqa: E731
    a1, a2, a3 = lerp(p[0], p[1], 0, 1), lerp(p[1], p[2], 1, 2), lerp(p[2], p[3], 2, 3)
    return lerp(lerp(a1, a2, 0, 2), lerp(a2, a3, 1, 3), 1, 2), k


def test_curve_passes_through_every_particle():
    x, chains, kinds = wavy()
    mesh = YarnMesh(chains, kinds, COLORS, S, SIDES)
    _, centre = rings(mesh, mesh.vertices(x, RADIUS)[0])
    assert len(centre) == offsets(chains)[-1]
    for c, o in zip(chains, offsets(chains)):
        np.testing.assert_allclose(centre[o + S * np.arange(len(c))], x[c], atol=1e-5)


def test_curve_is_the_barry_goldman_pyramid():
    x, chains, kinds = wavy()
    mesh = YarnMesh(chains, kinds, COLORS, S, SIDES)
    _, centre = rings(mesh, mesh.vertices(x, RADIUS)[0])
    c, o = chains[0], 0
    for i in range(1, len(c) - 2):          # inner segments: four real control points
        for s in range(S):
            _, k = pyramid(x[c[i - 1:i + 3]], 0)
            want, _ = pyramid(x[c[i - 1:i + 3]], k[1] + s / S * (k[2] - k[1]))
            np.testing.assert_allclose(centre[o + i * S + s], want, atol=1e-5)
    # the ends' phantom points are reflections: P_-1 = 2 P0 - P1
    p = np.stack([2 * x[c[0]] - x[c[1]], x[c[0]], x[c[1]], x[c[2]]])
    _, k = pyramid(p, 0)
    want, _ = pyramid(p, k[1] + 0.5 * (k[2] - k[1]))
    np.testing.assert_allclose(centre[S // 2], want, atol=1e-5)


def test_tubes_are_round_with_radial_unit_normals():
    x, chains, kinds = wavy()
    x[5] = x[4]                             # coincident particles must not give NaN
    mesh = YarnMesh(chains, kinds, COLORS, S, SIDES)
    pos, nrm = mesh.vertices(x, RADIUS)
    assert pos.shape == nrm.shape == (mesh.vertex_count, 3)
    assert pos.dtype == nrm.dtype == np.float32
    assert np.isfinite(pos).all() and np.isfinite(nrm).all()
    p, centre = rings(mesh, pos)
    r = p - centre
    # float32 vertices: their rounding, relative to the coordinates, on top of 1e-5 of the radius
    tol = 1e-5 * RADIUS + 4 * np.finfo(np.float32).eps * np.abs(x).max()
    np.testing.assert_allclose(np.linalg.norm(r, axis=-1), RADIUS, atol=tol, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1), 1, rtol=1e-5)
    np.testing.assert_allclose(nrm.reshape(p.shape), r / RADIUS, atol=tol / RADIUS)
    # where the curve stands still (x4 = x5) the rings face along the neighbours' chord
    chord = (x[6] - x[3]) / np.linalg.norm(x[6] - x[3])
    assert np.abs(nrm.reshape(p.shape)[:, 4 * S:5 * S] @ chord).max() < 1e-3


def test_centripetal_no_overshoot_at_a_sharp_turn(monkeypatch):
    """Two close points between two far ones: uniform Catmull-Rom swings out in a loop whose size
    is about that of the far spacing; the centripetal curve stays near the short chord."""
    x = np.array([[0, 0, 0], [1, 0, 0], [1.01, 0.01, 0], [2, 0, 0]], float)

    def worst():
        mesh = YarnMesh([np.arange(4)], [0], COLORS, samples=32, sides=SIDES)
        _, centre = rings(mesh, mesh.vertices(x, RADIUS)[0])
        a, b = x[1], x[2]
        q = centre[32:65] - a                  # the segment between the close points
        along = np.clip(q @ (b - a) / np.dot(b - a, b - a), 0, 1)
        return np.linalg.norm(q - along[:, None] * (b - a), axis=1).max() / np.linalg.norm(b - a)

    assert worst() < 1
    monkeypatch.setattr(yarns, "ALPHA", 0.0)    # uniform Catmull-Rom fails the same check
    assert worst() > 1


def test_frame_does_not_twist():
    """A chain turning from horizontal to vertical (where the per-ring reference axis switches):
    the parallel-transported frame turns each ring only a little from the one before."""
    th = np.linspace(0, np.pi / 2, 12)
    x = np.stack([np.sin(th), 1 - np.cos(th), 0.2 * th], -1)
    mesh = YarnMesh([np.arange(12)], [0], COLORS, S, SIDES)
    nrm = mesh.vertices(x, RADIUS)[1].reshape(SIDES, -1, 3)[0]
    assert np.degrees(np.arccos(np.clip((nrm[1:] * nrm[:-1]).sum(1), -1, 1))).max() < 10


def test_frame_is_rotation_minimising():
    """On a helix, each ring's normal is the one before carried along by the smallest rotation
    between their tangents (parallel transport, computed here one ring after another)."""
    th = np.linspace(0, 4 * np.pi, 30)
    x = np.stack([np.cos(th), 0.3 * th, np.sin(th)], -1) * 0.1
    mesh = YarnMesh([np.arange(30)], [0], COLORS, S, SIDES)
    nrm = mesh.vertices(x, RADIUS)[1].reshape(SIDES, -1, 3).astype(float)
    t = np.cross(nrm[0], nrm[1])            # sides 0 and 1 turn about the tangent
    t /= np.linalg.norm(t, axis=1)[:, None]
    n = [nrm[0, 0]]
    for a, b in zip(t[:-1], t[1:]):
        k, c, v = np.cross(a, b), a @ b, n[-1]
        n.append(v * c + np.cross(k, v) + k * (k @ v) / (1 + c))
    angle = np.degrees(np.arccos(np.clip((np.array(n) * nrm[0]).sum(1), -1, 1)))
    assert angle.max() < 0.2


def test_triangles_stay_within_a_chain_and_face_outward():
    x, chains, kinds = wavy()
    mesh = YarnMesh(chains, kinds, COLORS, S, SIDES)
    pos, nrm = mesh.vertices(x, RADIUS)
    t = mesh.triangles
    assert t.dtype == np.int32 and t.shape == (SIDES * 2 * S * sum(len(c) - 1 for c in chains), 3)
    assert t.min() >= 0 and t.max() < mesh.vertex_count
    o = offsets(chains)
    chain_of_ring = np.repeat(np.arange(len(chains)), np.diff(o))
    chain_of_vertex = np.tile(chain_of_ring, SIDES)
    assert (chain_of_vertex[t] == chain_of_vertex[t[:, :1]]).all()
    face = np.cross(pos[t[:, 1]] - pos[t[:, 0]], pos[t[:, 2]] - pos[t[:, 0]])
    assert ((face * nrm[t].sum(1)).sum(1) > 0).all()


def test_colours_follow_kinds():
    x, chains, kinds = wavy()
    mesh = YarnMesh(chains, kinds, COLORS, S, SIDES)
    o = offsets(chains)
    want = np.tile(COLORS[np.repeat(kinds, np.diff(o))], (SIDES, 1))
    assert mesh.colors.shape == (mesh.vertex_count, 3) and mesh.colors.dtype == np.float32
    np.testing.assert_allclose(mesh.colors, want, rtol=1e-6)


def test_empty():
    mesh = YarnMesh([], [], COLORS)
    assert mesh.vertex_count == 0 and mesh.triangles.shape == (0, 3)
    pos, nrm = mesh.vertices(np.zeros((5, 3)), RADIUS)
    assert pos.shape == nrm.shape == (0, 3)


@pytest.mark.parametrize("k", [2, 3])
def test_short_chains(k):
    x = np.array([[0, 0, 0], [1, 0.5, 0], [2, 0, 1]], float)[:k]
    mesh = YarnMesh([np.arange(k)], [1], COLORS, S, SIDES)
    _, centre = rings(mesh, mesh.vertices(x, RADIUS)[0])
    np.testing.assert_allclose(centre[::S], x, atol=1e-6)
