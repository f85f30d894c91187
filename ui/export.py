"""Mesh export for headless recordings (`--export DIR`): the cloth as other tools read it.

Each frame becomes `DIR/cloth_{frame:05d}.ply` (binary PLY through meshio: float32 x y z,
nx ny nz, s t, triangle faces), and all frames together one animated USD stage
`DIR/cloth.usdc` (pxr): a UsdGeom.Mesh at /Cloth/Mesh with time-sampled points, normals and
extent every frame, and faceVertexCounts, faceVertexIndices and primvars:st whenever the torn
topology changes. Only live particles that a triangle holds are written, renumbered 0..V-1; a
split copy gets its parent's rest (s, t). (s, t) are the grid coordinates Cloth.particle_at
takes, (i, j) / (n - 1), which is also what Blender's PLY importer reads as UVs.
"""
import os
from dataclasses import dataclass

import meshio
import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt

from .render import cloth_triangles


@dataclass
class MeshFrame:
    """One frame of the cloth as a plain triangle mesh (numpy)."""
    points: np.ndarray      # (V, 3) float32 positions (m)
    normals: np.ndarray     # (V, 3) float32 unit vertex normals
    uv: np.ndarray          # (V, 2) float32 rest grid coordinates in [0, 1]
    faces: np.ndarray       # (T, 3) int32 indices into points, counter-clockwise
    particles: np.ndarray   # (V,) the cloth's particle index of each vertex


def mesh_of(cloth):
    """The cloth's live triangles over the live particles they hold, renumbered densely."""
    x = cloth.positions()
    tri, alive = cloth_triangles(cloth)
    tri = tri[alive & (tri >= 0).all(1) & (tri < len(x)).all(1)]        # live triangles only
    used = np.unique(tri)
    index = np.full(len(x), -1, np.int32)
    index[used] = np.arange(len(used), dtype=np.int32)
    faces = index[tri]
    points = x[used].astype(np.float32)
    return MeshFrame(points, vertex_normals(points, faces), rest_uv(cloth, used), faces, used)


def vertex_normals(points, faces):
    """Area-weighted vertex normals of the exported faces (a torn edge's two sides get their
    own); a vertex whose triangles have no area gets +y."""
    p = points.astype(np.float64)
    fn = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    n = np.zeros_like(p)
    np.add.at(n, faces.ravel(), np.repeat(fn, 3, axis=0))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 1e-30, n / np.maximum(length, 1e-300), [0.0, 1.0, 0.0])
    return n.astype(np.float32)


def rest_uv(cloth, particles):
    """(s, t) of each particle: its grid cell (i, j) scaled to [0, 1], a copy's from its
    parent (Views.origins)."""
    top = cloth.top
    origin = cloth.views.origins()[particles]
    span = np.maximum(top.grid_ij.max(0), 1) if len(top.grid_ij) else np.ones(2)
    return (top.grid_ij[origin] / span).astype(np.float32)


def write_ply(path, m):
    """A binary PLY: vertex x y z nx ny nz s t (float32), face vertex_indices (int32)."""
    data = {"nx": m.normals[:, 0], "ny": m.normals[:, 1], "nz": m.normals[:, 2],
            "s": m.uv[:, 0], "t": m.uv[:, 1]}
    mesh = meshio.Mesh(m.points, [("triangle", m.faces)],
                       point_data={k: np.ascontiguousarray(v) for k, v in data.items()})
    meshio.write(path, mesh, file_format="ply", binary=True)


def new_stage(path, fps):
    """An empty USD stage: Y up, metres, `fps` time codes a second, an Xform /Cloth (the
    default prim) holding a double-sided, unsubdivided Mesh /Cloth/Mesh."""
    old = Sdf.Layer.Find(path)          # a layer open from an earlier export in this process
    if old is not None:
        old.Clear()
    stage = Usd.Stage.Open(old) if old is not None else Usd.Stage.CreateNew(path)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Cloth").GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/Cloth/Mesh")
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateDoubleSidedAttr(True)
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    return stage, mesh


class MeshExporter:
    """Writes frames of a cloth to `folder` (created if missing): a PLY each, and one USD
    stage of all of them, saved by close(). Also a context manager."""

    def __init__(self, folder, fps):
        os.makedirs(folder, exist_ok=True)
        self.folder, self.fps = folder, fps
        self.usd_path = os.path.join(folder, "cloth.usdc")
        self.stage, self.mesh = new_stage(self.usd_path, fps)
        self.st = UsdGeom.PrimvarsAPI(self.mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        self.first = self.last = None
        self.faces = self.particles = None      # the topology last written to the stage
        self.written = 0

    def ply_path(self, frame):
        return os.path.join(self.folder, f"cloth_{frame:05d}.ply")

    def write(self, cloth, frame):
        """Frame `frame` (an int, the USD time code): its PLY now, its USD samples in memory.
        Returns the PLY's path."""
        m = mesh_of(cloth)
        path = self.ply_path(frame)
        write_ply(path, m)
        self.add_usd_frame(m, frame)
        self.first = frame if self.first is None else min(self.first, frame)
        self.last = frame if self.last is None else max(self.last, frame)
        self.written += 1
        return path

    def add_usd_frame(self, m, frame):
        """Points, normals and extent at time code `frame`; the faces and st too when the
        topology differs from the last frame written (USD holds them until the next sample)."""
        t = Usd.TimeCode(frame)
        points = Vt.Vec3fArray.FromNumpy(m.points)
        self.mesh.GetPointsAttr().Set(points, t)
        self.mesh.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(m.normals), t)
        self.mesh.GetExtentAttr().Set(UsdGeom.Mesh.ComputeExtent(points), t)
        if self.faces is None or not (np.array_equal(self.faces, m.faces)
                                      and np.array_equal(self.particles, m.particles)):
            counts = np.full(len(m.faces), 3, np.int32)
            self.mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(counts), t)
            self.mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(m.faces.ravel()), t)
            self.st.Set(Vt.Vec2fArray.FromNumpy(m.uv), t)
            self.faces, self.particles = m.faces, m.particles

    def close(self):
        """Set the stage's start and end time codes to the frames written and save it."""
        if self.stage is None:
            return
        if self.first is not None:
            self.stage.SetStartTimeCode(self.first)
            self.stage.SetEndTimeCode(self.last)
        self.stage.GetRootLayer().Save()
        self.stage = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
