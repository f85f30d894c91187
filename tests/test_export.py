"""Mesh export (ui/export.py): a torn cloth's PLY frames read back with plyfile (not meshio,
which wrote them) and its USD stage read back with pxr."""
import numpy as np
import pytest
from plyfile import PlyData
from pxr import Usd, UsdGeom

import scenes
from cloth import Cloth
from helpers import mesh_problems, small, small_tear
from ui.export import MeshExporter

FRAMES = 4          # frame 0 whole, then a slit and three frames of it opening


def slit(c, row, lo, hi):
    """Split the particles of grid row `row` from column lo to hi with a horizontal plane:
    a slit across part of the sheet, which gravity then opens."""
    t = c.tearing
    x, v = c.x.to_numpy(), c.v.to_numpy()
    t.held = set()
    n = c.scene.n
    for i in range(lo, hi + 1):
        t.split(c.particle_at(i / (n - 1), row / (n - 1)), np.array([0.0, 1.0, 0.0]), x, v)
    t.push(x, v)


def read_ply(path):
    ply = PlyData.read(str(path))
    vert = ply["vertex"].data
    xyz = np.stack([vert["x"], vert["y"], vert["z"]], 1)
    normal = np.stack([vert["nx"], vert["ny"], vert["nz"]], 1)
    st = np.stack([vert["s"], vert["t"]], 1)
    faces = np.stack(ply["face"].data["vertex_indices"])
    return ply, xyz, normal, st, faces


def boundary_edges(faces):
    """Edges that one triangle holds, as sorted vertex pairs."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    return uniq[count == 1]


def rest_edges(faces, st, n):
    """Boundary edges as pairs of rest grid cells (i, j), read from the vertices' (s, t): a
    torn copy carries its parent's, so an edge keeps its name across frames."""
    cell = np.rint(st * (n - 1)).astype(int)
    ends = cell[boundary_edges(faces)]                                  # (E, 2, 2)
    return {tuple(sorted(map(tuple, e))) for e in ends.tolist()}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tear_mesh")
    sc = small(small_tear(), n=12, ground=None, drags=())
    c = Cloth(sc)
    whole = c.live_particles[None]
    with MeshExporter(str(folder), sc.fps) as ex:
        ex.write(c, 0)
        slit(c, 6, 3, 8)
        assert mesh_problems(c) == []
        for f in range(1, FRAMES):
            c.step()
            ex.write(c, f)
        assert c.live_particles[None] > whole
        last = ex.ply_path(FRAMES - 1)
    return folder, c, last


def test_the_ply_frames_hold_the_live_mesh_and_the_torn_topology(exported):
    folder, c, _ = exported
    frames = [read_ply(folder / f"cloth_{f:05d}.ply") for f in range(FRAMES)]
    for ply, xyz, normal, st, faces in frames:
        assert ply.text is False                               # binary
        assert xyz.dtype == np.float32 and faces.min() >= 0 and faces.max() < len(xyz)
        assert len(np.unique(faces)) == len(xyz)              # no unused vertex
        assert np.allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-5)
        assert (st >= 0).all() and (st <= 1).all()
        assert len(faces) == c.triangle_count
    _, xyz, _, st, faces = frames[-1]
    tri = c.tri.to_numpy().reshape(-1, 3)
    assert len(xyz) == len(np.unique(tri))                     # the particles triangles hold
    first, torn = frames[0], frames[-1]
    assert len(torn[1]) > len(first[1])                       # split copies
    before = {tuple(e) for e in boundary_edges(first[4]).tolist()}
    after = {tuple(e) for e in boundary_edges(torn[4]).tolist()}
    assert len(after) > len(before)
    # the new boundary edges run along the slit: row 6, from column 2 to 9
    n = c.scene.n
    new = rest_edges(torn[4], torn[3], n) - rest_edges(first[4], first[3], n)
    assert new and {p for e in new for p in e} <= {(i, 6) for i in range(2, 10)}
    # a copy carries its parent's rest (s, t): duplicated (s, t) pairs exist only when torn
    assert len(np.unique(first[3], axis=0)) == len(first[3])
    assert len(np.unique(st, axis=0)) < len(st)


def test_an_exported_frame_is_the_cloths_positions(exported):
    _, c, last = exported
    _, xyz, _, _, faces = read_ply(last)
    x = c.positions()
    used = np.unique(c.tri.to_numpy())
    assert np.array_equal(xyz, x[used])
    assert np.array_equal(x[used][faces], x[c.tri.to_numpy().reshape(-1, 3)])


def test_the_usd_stage_animates_every_frame_and_ends_on_the_last_ply(exported):
    folder, _, last = exported
    stage = Usd.Stage.Open(str(folder / "cloth.usdc"))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, FRAMES - 1)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Cloth/Mesh"))
    assert mesh.GetPointsAttr().GetTimeSamples() == list(range(FRAMES))
    assert len(mesh.GetFaceVertexIndicesAttr().GetTimeSamples()) >= 2   # the topology changed
    end = Usd.TimeCode(FRAMES - 1)
    points = np.array(mesh.GetPointsAttr().Get(end))
    _, xyz, normal, st, faces = read_ply(last)
    assert np.array_equal(points, xyz)
    assert np.array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get(end)), faces.ravel())
    assert np.array_equal(np.array(mesh.GetNormalsAttr().Get(end)), normal)
    prim = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    assert prim.GetInterpolation() == UsdGeom.Tokens.vertex
    assert np.array_equal(np.array(prim.Get(end)), st)
    first = np.array(mesh.GetPointsAttr().Get(Usd.TimeCode(0)))
    assert len(first) < len(points)


def test_the_command_line_exports_a_frame_a_video_frame(tmp_path):
    import os
    import subprocess
    import sys
    from conftest import ROOT
    folder = tmp_path / "mesh"
    cmd = [sys.executable, os.path.join(ROOT, "main.py"), "--headless", "--scene", "tear", "--set",
           "n=10", "--frames", "5", "--out", str(tmp_path / "t.gif"), "--width", "64", "--height",
           "48", "--renderer", "software"]
    r = subprocess.run(cmd + ["--export", str(folder)], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(folder)) == ["cloth.usdc"] + [f"cloth_{k:05d}.ply" for k in range(5)]
    assert len(read_ply(folder / "cloth_00004.ply")[1]) == 100
    stage = Usd.Stage.Open(str(folder / "cloth.usdc"))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 4)
    bad = subprocess.run(cmd[:2] + ["--export", str(folder)], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--headless" in bad.stderr
