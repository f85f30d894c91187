"""--compare KEY=VALUE[;KEY=VALUE] (repeatable): copies of one scene side by side, one a flag,
driven by the same input. Every copy simulates in the scene's own coordinates (so identical
settings give bit-identical cloths); only the picture shifts copy k by `offsets[k]` along x.
A grab or cut on one copy is mirrored to the others as the same particle and the same target
relative to each copy's placement. A copy that blows up freezes, labelled, and the others go
on (showing the explosion is the point)."""
import dataclasses
import sys

import numpy as np
import taichi as ti

from cloth import SceneError
from cloth.session import Session, rebuilds
from cloth.sim import Unstable

from . import geometry, render
from .record import stats_row

GAP = 0.3           # between copies, as a fraction of a cloth's width


def parse(texts, scene):
    """The --compare values as lists of KEY=VALUE strings, each checked against the scene
    (SceneError, one line, for a bad one)."""
    out = []
    for text in texts:
        pairs = [p.strip() for p in text.split(";") if p.strip()]
        if not pairs:
            raise SceneError(f"--compare '{text}': expected KEY=VALUE[;KEY=VALUE]")
        try:
            scene.with_overrides(pairs)
        except SceneError as e:
            raise SceneError(f"--compare '{text}': {e}") from None
        out.append(pairs)
    return out


class CopySession(Session):
    """A Session whose cloth is the scene with this copy's settings (after resets and scene
    switches too)."""

    def __init__(self, scene, overrides, **kw):
        self.overrides = list(overrides)
        super().__init__(scene, **kw)

    def make_cloth(self, scene):
        own = scene.with_overrides(self.overrides) if self.overrides else scene
        return super().make_cloth(own)


class Copies:
    """The copies, with the Session calls the app and the recorder make (apply, step, cloth)."""

    def __init__(self, scene, overrides, seed=0, interactive=False, loader=None, log=sys.stderr):
        self.labels = ["; ".join(o) for o in overrides]
        self.sessions = [CopySession(scene, o, seed=seed, interactive=interactive, loader=loader)
                         for o in overrides]
        self.log = log
        self.frozen = {}            # copy -> what happened to it ("blew up at frame N")
        self.events = []
        self.place()

    def close(self):
        for s in self.sessions:
            s.drop_cloth()

    @property
    def cloths(self):
        return [s.cloth for s in self.sessions]

    @property
    def cloth(self):
        """Copy 0's cloth: what the panel reads; a new one means another scene."""
        return self.sessions[0].cloth

    @property
    def starts(self):
        return self.sessions[0].starts

    @property
    def tick(self):
        return self.sessions[0].tick

    @property
    def orbit(self):
        return self.sessions[0].orbit

    def place(self):
        """x offsets of the copies, centred on the scene's own place."""
        x = self.cloth.top.rest
        width = float(np.ptp(x[:, 0])) if len(x) else 1.0
        step = (1.0 + GAP) * max(width, 0.5 * self.cloth.scene.size)
        k = len(self.sessions)
        self.offsets = [np.array([(i - (k - 1) / 2) * step, 0.0, 0.0]) for i in range(k)]
        self.step_x = step

    def hit(self, origin, direction):
        """(copy, particle) under a ray in the picture's coordinates, the nearest hit, or None."""
        best = None
        for k, c in enumerate(self.cloths):
            o = np.asarray(origin, float) - self.offsets[k]
            p = c.pick(o, direction)
            if p is not None:
                dist = float(np.linalg.norm(c.positions()[p] - o))
                if best is None or dist < best[0]:
                    best = (dist, k, p)
        return None if best is None else best[1:]

    def apply(self, kind, **data):
        """The same event to every copy (a reset or scene switch thaws frozen copies)."""
        out = [s.apply(kind, **data) for s in self.sessions]
        if kind in ("reset", "scene") or (kind == "set" and rebuilds(data["values"])):
            self.frozen.clear()
            self.place()
        return any(out)

    def step(self):
        for k, s in enumerate(self.sessions):
            if k in self.frozen:
                continue
            try:
                s.step()
            except Unstable as e:
                self.frozen[k] = f"blew up at frame {e.frame}: frozen"
                print(f"copy {k + 1} ({self.labels[k]}): {e}; frozen, the others go on",
                      file=self.log)

    def rows(self):
        """One stats row a running copy, with its `copy` (0-based) and `copy_label`."""
        return [stats_row(c, copy=k, copy_label=self.labels[k])
                for k, c in enumerate(self.cloths) if k not in self.frozen]


class CopiesDriver:
    """Headless: each copy plays the scene's scripted drags (the same particle and offset)."""

    def __init__(self, copies):
        from cloth.script import DragScript
        self.copies = copies
        self.scripts = [DragScript(c, c.scene.drags) for c in copies.cloths]
        self.camera_orbit = None

    @property
    def cloth(self):
        return self.copies.cloth

    def before_frame(self):
        for k, s in enumerate(self.scripts):
            if k not in self.copies.frozen:
                s.before_frame()

    def step(self):
        self.copies.step()

    def rows(self):
        return self.copies.rows()


def widen(camera, scene, copies, aspect):
    """Back the scene's camera off along its view until every copy fits the picture; returns
    the new position."""
    (px, py, pz), look = scene.camera
    pos, look = np.array([px, py, pz], float), np.array(look, float)
    d = np.linalg.norm(pos - look)
    half = 0.5 * copies.step_x * len(copies.sessions)
    need = 1.1 * half / (np.tan(np.radians(22.5)) * aspect)
    pos = look + (pos - look) * max(1.0, need / d)
    camera.position(*pos)
    camera.lookat(*look)
    return pos


@ti.data_oriented
class CompareFrame(render.LitVertices):
    """What the renderers draw for the copies: every copy's cloth shifted by its offset, then
    the static geometry (colliders and pins a copy, one ground), in one mesh."""

    def __init__(self, copies):
        self.copies = copies
        cloths = copies.cloths
        sc = cloths[0].scene
        self.light_at = render.light_position(sc)
        self.base, n = [], 0
        for c in cloths:
            self.base.append(n)
            n += c.capacity
        parts = []
        for k, c in enumerate(cloths):
            st = geometry.static_meshes(dataclasses.replace(c.scene, ground=None),
                                        c.top.rest[c.top.pinned])
            if st is not None:
                parts.append((st[0] + copies.offsets[k].astype(np.float32), *st[1:]))
        if sc.ground is not None:
            parts.append(tuple(a.astype(np.float32) if a.dtype.kind == "f" else a.astype(np.int32)
                               for a in geometry.ground(sc.ground)))
        static, first = [np.zeros((0, 3), np.int32)], n
        for p in parts:
            static.append(p[3] + first)
            first += len(p[0])
        self.static_idx = np.concatenate(static).ravel().astype(np.int32)
        self.base_triangles = sum(c.triangle_count for c in cloths) + len(self.static_idx) // 3
        # each copy's yarns (render.YarnSlot) after the static geometry, in rooms of their own
        self.static_end = first
        self.yarns, vb, tb = {}, first, self.base_triangles
        for k, c in enumerate(cloths):
            if render.wants_yarns(c):
                self.yarns[k] = render.YarnSlot(c, vb, tb)
                vb, tb = vb + self.yarns[k].v_room, tb + self.yarns[k].t_room
        self.vertex_count, self.triangle_count = vb, self.base_triangles
        self.make_vertices(self.vertex_count)
        self.idx = ti.field(ti.i32, max(1, 3 * tb))
        pad, room = np.zeros((n, 3), np.float32), np.zeros((vb - first, 3), np.float32)
        if parts:
            self.pos.from_numpy(np.concatenate([pad] + [p[0] for p in parts] + [room]).astype(np.float32))
            self.nrm.from_numpy(np.concatenate([pad] + [p[1] for p in parts] + [room]).astype(np.float32))
            self.col.from_numpy(np.concatenate([pad] + [p[2] for p in parts] + [room]).astype(np.float32))
        self.versions = None
        self.update_indices()
        self.update(frozen_too=True)        # a copy that blows up in its first frame shows its start

    def update_indices(self):
        idx = []
        for c, b in zip(self.copies.cloths, self.base):
            tri, alive = render.cloth_triangles(c)
            idx.append(np.where(alive[:, None], tri, tri[:, :1]).ravel() + b)
        idx.append(self.static_idx)
        idx.append(np.zeros(self.idx.shape[0] - sum(len(i) for i in idx), np.int32))  # yarns' room
        self.idx.from_numpy(np.concatenate(idx).astype(np.int32))
        self.versions = [c.topology_version for c in self.copies.cloths]
        for y in self.yarns.values():
            y.key = None                # their indices went with it

    @ti.kernel
    def copy_cloth(self, base: ti.i32, n: ti.i32, off: ti.types.vector(3, ti.f32),
                   x: ti.template(), nrm: ti.template(), col: ti.template()):
        for i in range(n):
            self.pos[base + i] = x[i] + off
            self.nrm[base + i], self.col[base + i] = nrm[i], col[i]

    def update(self, strain_colors=False, frozen_too=False):
        cloths = self.copies.cloths
        if [c.topology_version for c in cloths] != self.versions:
            self.update_indices()
        for k, c in enumerate(cloths):
            if k in self.copies.frozen and not frozen_too:   # keeps its last finite picture
                continue
            c.compute_normals()
            c.update_render(int(strain_colors), float(c.params.tear_strain or 0.3))
            self.copy_cloth(self.base[k], c.live_particles[None],
                            ti.Vector(self.copies.offsets[k], ti.f32),
                            c.render_x, c.render_n, c.render_color)
            if k in self.yarns:
                self.yarns[k].update(self, self.copies.offsets[k])
        # the yarn rooms up to the last one in use (an unused room's zeros draw nothing)
        used = [y.tbase + y.triangles for y in self.yarns.values() if y.triangles]
        self.triangle_count = max([self.base_triangles] + used)
        self.light()

    rooms = property(lambda self: self.yarns)

    @property
    def drawn_vertices(self):
        """Vertices in use: the cloths', the static ones, the yarn rooms up to the last drawn."""
        return max([self.static_end] + [y.vbase + y.vertices for y in self.yarns.values() if y.vertices])
