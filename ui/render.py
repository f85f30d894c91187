"""Renderers that draw the same picture: GGUI (window or offscreen Vulkan) and a software
rasterizer written in Taichi kernels for machines without Vulkan. Both take the camera
matrices from ti.ui.Camera and draw the same lit vertex colours (ambient + one point light,
two-sided Lambert, at the vertices: Frame.light_vertices), interpolated across each triangle."""
import importlib
import sys

import numpy as np
import taichi as ti
from taichi.lang.impl import current_cfg
from taichi.ui.utils import get_field_info

from cloth import tearing

from . import geometry, yarns
from . import ggui_fix  # noqa: F401  (ti.ui.Window without lavapipe's per-frame shader leak)

# Taichi 1.7.4's SceneV2 hands the renderer raw pointers into numpy arrays it creates per
# call (vertex buffer, indices) and drops them before the frame is drawn: on CPU backends the
# draw reads freed memory and meshes vanish from random frames. Keep them alive two frames.
_ggui_scene = importlib.import_module("taichi.ui.scene")
_alive = [[], []]


def _kept(make):
    def wrapper(*args, **kwargs):
        arr = make(*args, **kwargs)
        _alive[-1].append(arr)
        return arr
    return wrapper


for _mod in (_ggui_scene, importlib.import_module("taichi.ui.canvas")):   # canvas.lines too
    _mod.get_vbo_field_v2 = _kept(_mod.get_vbo_field_v2)
    _mod.get_indices_field_v2 = _kept(_mod.get_indices_field_v2)


def _next_ggui_frame():
    _alive.pop(0)
    _alive.append([])

BACKGROUND = (0.93, 0.94, 0.96)
AMBIENT = 0.45
LIGHT = 0.7


def make_camera(scene):
    cam = ti.ui.Camera()
    (px, py, pz), (lx, ly, lz) = scene.camera
    cam.position(px, py, pz)
    cam.lookat(lx, ly, lz)
    cam.up(0, 1, 0)
    cam.fov(45)
    return cam


def light_position(scene):
    (px, py, pz), (lx, ly, lz) = scene.camera
    return (lx + 1.5, ly + 3.0, lz + 2.5)


YARN_SAMPLES, YARN_SIDES = 3, 6     # curve points per segment and sides of a tube


def wants_yarns(cloth):
    """Does a frame make room for this cloth's yarns? Where it frays or is drawn as yarns now
    (the room is every structural segment as a tube: 28 MB of vertices at 128 x 128, so the
    app makes a new frame when its key `y` first asks for it: App.fit_frame)."""
    sc = cloth.params
    return bool(len(cloth.top.triangles) and (tearing.info(sc.tear_model).yarns or sc.draw_yarns))


class YarnSlot:
    """One cloth's yarns (fraying's threads as tubes, ui/yarns.py) in a frame's fields: room for
    every structural segment as a tube from vertex `vbase` and triangle `tbase` on; the mesh
    rebuilt when the topology or the draw-as-yarns switch changed, the vertices every frame."""

    def __init__(self, cloth, vbase, tbase):
        self.cloth, self.vbase, self.tbase = cloth, vbase, tbase
        segments = int((cloth.top.family == 0).sum())
        self.v_room = segments * (YARN_SAMPLES + 1) * YARN_SIDES
        self.t_room = segments * YARN_SAMPLES * YARN_SIDES * 2
        self.mesh, self.key, self.chains = None, None, None
        self.vertices = self.triangles = 0          # drawn now

    def update(self, fr, offset=None):
        c = self.cloth
        whole = bool(c.params.draw_yarns)
        key = (c.topology_version, whole)
        if key != self.key:
            self.key = key
            chains, kinds = yarns.thread_chains(c.top, *c.yarn_segments(whole))
            flat = (np.concatenate(chains) if chains else np.zeros(0, np.int64),
                    np.array([len(ch) for ch in chains]), np.array(kinds))
            # a binding's release or a sheet spring's tear leaves the threads as they were:
            # the mesh stays, only its indices are written again (the frame's went with it)
            if self.chains is None or any(len(a) != len(b) or (a != b).any()
                                          for a, b in zip(flat, self.chains)):
                self.chains = flat
                self.mesh = yarns.YarnMesh(chains, kinds, np.array([yarns.WARP, yarns.WEFT]),
                                           YARN_SAMPLES, YARN_SIDES)
            m = self.mesh
            self.vertices, self.triangles = m.vertex_count, len(m.triangles)
            if m.vertex_count:
                write_indices(fr.idx, np.ascontiguousarray(m.triangles.ravel() + self.vbase,
                                                           dtype=np.int32), 3 * self.tbase)
                write_vertices(fr.col, m.colors.astype(np.float32), self.vbase)
        if self.mesh.vertex_count:
            pos, nrm = self.mesh.vertices(c.positions(), 0.5 * c.params.yarn_gap)
            if offset is not None:
                pos += np.asarray(offset, np.float32)
            write_vertices(fr.pos, pos, self.vbase)
            write_vertices(fr.nrm, nrm, self.vbase)


@ti.kernel
def write_indices(idx: ti.template(), a: ti.types.ndarray(), at: ti.i32):
    for k in range(a.shape[0]):
        idx[at + k] = a[k]


@ti.kernel
def write_vertices(f: ti.template(), a: ti.types.ndarray(), at: ti.i32):
    for k in range(a.shape[0]):
        f[at + k] = ti.Vector([a[k, 0], a[k, 1], a[k, 2]])


@ti.data_oriented
class LitVertices:
    """A frame's vertices in float32 fields: position, normal, albedo, and the lit colour that
    both renderers draw (light_vertices, after the frame's update)."""

    def make_vertices(self, nv):
        self.pos = ti.Vector.field(3, ti.f32, nv)
        self.nrm = ti.Vector.field(3, ti.f32, nv)
        self.col = ti.Vector.field(3, ti.f32, nv)
        self.lit = ti.Vector.field(3, ti.f32, nv)
        self._vbo = self._ibo = None         # GGUI's buffers (ggui_buffers)

    @ti.kernel
    def light_vertices(self, n: ti.i32, light: ti.types.vector(3, ti.f32)):
        """Ambient plus one point light, two-sided Lambert (either face takes the light, as
        GGUI's two_sided meshes), at the vertices: Gouraud shading. Lit per pixel, GGUI's
        shader cost lavapipe about 38 ms a window filled (ggui_fix)."""
        for i in range(n):
            nl = self.nrm[i].norm()
            diffuse = 0.0
            if nl > 0:
                diffuse = ti.abs(self.nrm[i].dot((light - self.pos[i]).normalized())) / nl
            self.lit[i] = self.col[i] * (AMBIENT + LIGHT * diffuse)

    def light(self):
        self.light_vertices(self.drawn_vertices, ti.Vector(self.light_at, ti.f32))

    @ti.kernel
    def pack_ggui(self, vbo: ti.types.ndarray(dtype=ti.f32, ndim=2), nv: ti.i32,
                  ibo: ti.types.ndarray(dtype=ti.i32, ndim=1), ni: ti.i32):
        """GGUI's vertex layout (position, normal, texture coordinate, RGBA) and indices, for
        the vertices and triangles drawn now only."""
        for i in range(nv):
            for k in ti.static(range(3)):
                vbo[i, k], vbo[i, 3 + k], vbo[i, 8 + k] = self.pos[i][k], self.nrm[i][k], self.lit[i][k]
            vbo[i, 6], vbo[i, 7], vbo[i, 11] = 0.0, 0.0, 1.0
        for k in range(ni):
            ibo[k] = self.idx[k]

    def ggui_buffers(self):
        """(vertices, indices) in numpy arrays kept by the frame, cut to what is drawn now.
        GGUI's scene.mesh makes and fills arrays the size of the whole fields every call: with
        fraying's yarn rooms (every structural segment as a tube) 250,000 vertices and a
        million indices a frame at 72 x 72, where none or few are drawn."""
        nv, ni = self.drawn_vertices, 3 * self.triangle_count
        if self._vbo is None:               # (made on the first GGUI draw: the software renderer needs none)
            self._vbo = np.zeros((self.pos.shape[0], 12), np.float32)
            self._ibo = np.zeros(self.idx.shape[0], np.int32)
        self.pack_ggui(self._vbo, nv, self._ibo, ni)
        return self._vbo[:nv], self._ibo[:ni]


@ti.data_oriented
class Frame(LitVertices):
    """What both renderers draw: one mesh of the cloth followed by the static geometry
    (ground, colliders, pins) and the yarns (YarnSlot), in float32 fields. One mesh a frame
    also keeps GGUI on the software Vulkan driver from dropping meshes between draws."""

    def __init__(self, cloth):
        self.cloth = cloth
        sc = cloth.scene
        st = geometry.static_meshes(sc, cloth.top.rest[cloth.top.pinned])
        self.light_at = light_position(sc)
        self.nc, self.tc = cloth.capacity, cloth.triangle_count
        ns, ts = (0, 0) if st is None else (len(st[0]), len(st[3]))
        self.yarns = YarnSlot(cloth, self.nc + ns, self.tc + ts) if wants_yarns(cloth) else None
        yv, yt = (self.yarns.v_room, self.yarns.t_room) if self.yarns else (0, 0)
        nv = self.nc + ns + yv
        self.vertex_count, self.triangle_count = nv, self.tc + ts
        self.base_triangles = self.tc + ts
        self.make_vertices(nv)
        self.idx = ti.field(ti.i32, max(1, 3 * (self.triangle_count + yt)))
        zeros, room = np.zeros((self.nc, 3), np.float32), np.zeros((yv, 3), np.float32)
        if st is not None:      # (from_numpy wants the whole field: the yarns' room too)
            self.pos.from_numpy(np.concatenate([zeros, st[0], room]))
            self.nrm.from_numpy(np.concatenate([zeros, st[1], room]))
            self.col.from_numpy(np.concatenate([zeros, st[2], room]))
        self.static_idx = None if st is None else (st[3] + self.nc).ravel().astype(np.int32)
        self.update_indices()
        self.version = cloth.topology_version

    def update_indices(self):
        """Cloth triangles, then static ones (call again when tearing changes the cloth's);
        a triangle its tear model dropped is drawn as a point (no pixels)."""
        tri, alive = cloth_triangles(self.cloth)
        cloth_idx = np.where(alive[:, None], tri, tri[:, :1]).ravel()
        parts = [cloth_idx] + ([self.static_idx] if self.static_idx is not None else [])
        parts.append(np.zeros(self.idx.shape[0] - sum(len(p) for p in parts), np.int64))
        self.idx.from_numpy(np.concatenate(parts).astype(np.int32))
        if self.yarns is not None:
            self.yarns.key = None       # its indices went with it

    @ti.kernel
    def copy_cloth(self, n: ti.i32, x: ti.template(), nrm: ti.template(), col: ti.template()):
        for i in range(n):
            self.pos[i], self.nrm[i], self.col[i] = x[i], nrm[i], col[i]

    @property
    def drawn_vertices(self):
        """Vertices in use: the cloth's, the static ones and the yarns' drawn now."""
        y = self.yarns
        return y.vbase + y.vertices if y else self.vertex_count

    @property
    def rooms(self):
        """The yarn rooms by copy (one cloth here: copy 0), as CompareFrame.yarns."""
        return {0: self.yarns} if self.yarns else {}

    def update(self, strain_colors=False):
        c = self.cloth
        if c.topology_version != self.version:      # tearing re-pointed triangles
            self.update_indices()
            self.version = c.topology_version
        c.compute_normals()
        c.update_render(int(strain_colors), float(c.params.tear_strain or 0.3))
        self.copy_cloth(c.live_particles[None], c.render_x, c.render_n, c.render_color)
        if self.yarns is not None:
            self.yarns.update(self)
            self.triangle_count = self.base_triangles + self.yarns.triangles
        self.light()


def cloth_triangles(cloth):
    """(T, 3) triangle indices and which of them are part of the surface: all, unless the
    tear model drops triangles that lost an edge (tear_model=break)."""
    tri = cloth.tri.to_numpy()[: 3 * cloth.triangle_count].reshape(-1, 3)
    alive = cloth.tearing.triangle_alive if cloth.tearing is not None else None
    return tri, np.ones(len(tri), bool) if alive is None else alive


class GGUIRenderer:
    name = "ggui"

    def __init__(self, frame, width, height, window=None):
        self.frame, self.width, self.height = frame, width, height
        self.window = window or ti.ui.Window("Tearcloth", (width, height), show_window=False,
                                             vsync=False)
        self.canvas = self.window.get_canvas()
        self.scene3d = self.window.get_scene()

    def draw(self, camera, wireframe=False):
        fr, s = self.frame, self.scene3d
        _next_ggui_frame()
        self.canvas.set_background_color(BACKGROUND)
        s.set_camera(camera)
        s.ambient_light((1.0, 1.0, 1.0))   # no point light: the colour drawn is fr.lit's
        # what s.mesh(fr.pos, indices=fr.idx, normals=fr.nrm, per_vertex_color=fr.lit,
        # two_sided=True, ...) hands GGUI, from buffers cut to what is drawn (ggui_buffers)
        vbo, ibo = fr.ggui_buffers()
        s.scene.mesh(get_field_info(vbo), True, get_field_info(ibo), (0.5, 0.5, 0.5), True,
                     len(ibo), 0, len(vbo), 0, wireframe)
        self.canvas.scene(s)

    def render(self, camera):
        """An offscreen frame as (height, width, 3) uint8, row 0 at the top."""
        self.draw(camera)
        img = self.window.get_image_buffer_as_numpy()
        return _to_rgb8(img)


@ti.data_oriented
class SoftwareRenderer:
    """A z-buffered triangle rasterizer in Taichi kernels. Depth and triangle id are packed in
    one 64-bit key and resolved with atomic_min, so the picture does not depend on thread order."""
    name = "software"

    def __init__(self, frame, width, height, per_pixel=False):
        self.frame, self.width, self.height, self.per_pixel = frame, width, height, per_pixel
        self.pos, self.nrm, self.col, self.lit, self.idx = frame.pos, frame.nrm, frame.col, frame.lit, frame.idx
        self.scr = ti.Vector.field(3, ti.f32, frame.vertex_count)   # pixel x, y (up), depth w
        self.key = ti.field(ti.i64, (width, height))
        self.img = ti.Vector.field(3, ti.f32, (width, height))

    @ti.kernel
    def project(self, m: ti.types.matrix(4, 4, ti.f32), nv: ti.i32):
        """Clip = M (x, 1) with M = (V P)^T from ti.ui.Camera; screen in pixels, y up."""
        for i in range(nv):
            p = self.pos[i]
            h = m @ ti.Vector([p.x, p.y, p.z, 1.0])
            w = h.w
            self.scr[i] = ti.Vector([(h.x / w + 1.0) * 0.5 * self.width,
                                     (h.y / w + 1.0) * 0.5 * self.height, w])

    @ti.kernel
    def clear(self):
        for i, j in self.key:
            self.key[i, j] = ti.i64(0x7FFFFFFFFFFFFFFF)

    @ti.func
    def depth_key(self, w, ident):
        q = ti.cast(ti.min(w, 1000.0) / 1000.0 * 2147483647.0, ti.i64)
        return (q << 32) | ti.cast(ident, ti.i64)

    @ti.kernel
    def raster(self, count: ti.i32):
        """For each triangle, every pixel centre it covers bids its (depth, id) key."""
        for t in range(count):
            a, b, c = self.scr[self.idx[3 * t]], self.scr[self.idx[3 * t + 1]], self.scr[self.idx[3 * t + 2]]
            if a.z > 0.01 and b.z > 0.01 and c.z > 0.01:
                area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
                if ti.abs(area) > 1e-12:
                    x0 = ti.max(0, ti.cast(ti.floor(ti.min(a.x, b.x, c.x)), ti.i32))
                    x1 = ti.min(self.width - 1, ti.cast(ti.ceil(ti.max(a.x, b.x, c.x)), ti.i32))
                    y0 = ti.max(0, ti.cast(ti.floor(ti.min(a.y, b.y, c.y)), ti.i32))
                    y1 = ti.min(self.height - 1, ti.cast(ti.ceil(ti.max(a.y, b.y, c.y)), ti.i32))
                    for px, py in ti.ndrange((x0, x1 + 1), (y0, y1 + 1)):
                        bary = barycentric(a, b, c, px + 0.5, py + 0.5, area)
                        if bary.min() >= 0:
                            inv_w = bary.x / a.z + bary.y / b.z + bary.z / c.z
                            ti.atomic_min(self.key[px, py], self.depth_key(1.0 / inv_w, t))

    @ti.kernel
    def shade(self, light: ti.types.vector(3, ti.f32), per_pixel: ti.template()):
        """Resolve each pixel's winning triangle: its vertices' lit colours interpolated,
        perspective-correct (as GGUI draws them); or, `per_pixel`, the normal and albedo
        interpolated and lit at the pixel (how both renderers drew before: the reference the
        tests hold the vertex lighting to)."""
        for px, py in self.key:
            key = self.key[px, py]
            rgb = ti.Vector(BACKGROUND)
            if key != ti.i64(0x7FFFFFFFFFFFFFFF):
                t = ti.cast(key & ti.i64(0xFFFFFFFF), ti.i32)
                ia, ib, ic = self.idx[3 * t], self.idx[3 * t + 1], self.idx[3 * t + 2]
                a, b, c = self.scr[ia], self.scr[ib], self.scr[ic]
                area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
                bary = barycentric(a, b, c, px + 0.5, py + 0.5, area)
                lam = ti.Vector([bary.x / a.z, bary.y / b.z, bary.z / c.z])
                lam /= lam.sum()
                if ti.static(per_pixel):
                    pos = lam.x * self.pos[ia] + lam.y * self.pos[ib] + lam.z * self.pos[ic]
                    n = (lam.x * self.nrm[ia] + lam.y * self.nrm[ib] + lam.z * self.nrm[ic]).normalized()
                    albedo = lam.x * self.col[ia] + lam.y * self.col[ib] + lam.z * self.col[ic]
                    diffuse = ti.abs(n.dot((light - pos).normalized()))
                    rgb = albedo * (AMBIENT + LIGHT * diffuse)
                else:
                    rgb = lam.x * self.lit[ia] + lam.y * self.lit[ib] + lam.z * self.lit[ic]
            self.img[px, py] = ti.min(rgb, 1.0)

    def render(self, camera):
        fr = self.frame
        aspect = self.width / self.height
        vp = np.array(camera.get_view_matrix()) @ np.array(camera.get_projection_matrix(aspect))
        m = vp.T.astype(np.float32)
        self.project(m, fr.drawn_vertices)
        self.clear()
        self.raster(fr.triangle_count)
        self.shade(ti.Vector(fr.light_at, ti.f32), self.per_pixel)
        return _to_rgb8(self.img.to_numpy())


@ti.func
def barycentric(a, b, c, x, y, area):
    w0 = ((b.x - x) * (c.y - y) - (b.y - y) * (c.x - x)) / area
    w1 = ((c.x - x) * (a.y - y) - (c.y - y) * (a.x - x)) / area
    return ti.Vector([w0, w1, 1.0 - w0 - w1])


def _field_from(arr, dim):
    f = ti.Vector.field(dim, ti.f32, len(arr))
    f.from_numpy(arr.astype(np.float32))
    return f


def _to_rgb8(img):
    """(width, height, C) float buffer with y up -> (height, width, 3) uint8 with row 0 on top
    (one pass in a kernel, 2.7 ms a 640 x 480 frame here: numpy's clip, transpose, scale and
    cast took 9.7 ms, half of a recorded frame's render)."""
    if current_cfg().arch not in (ti.x64, ti.arm64):        # (a device would copy both ways)
        rgb = np.clip(img[..., :3], 0, 1).transpose(1, 0, 2)[::-1]
        return np.ascontiguousarray((rgb * 255 + 0.5).astype(np.uint8))
    img = np.ascontiguousarray(img, dtype=np.float32)
    out = np.empty((img.shape[1], img.shape[0], 3), np.uint8)
    rgb8_rows_down(img, out)
    return out


@ti.kernel
def rgb8_rows_down(img: ti.types.ndarray(dtype=ti.f32, ndim=3), out: ti.types.ndarray(dtype=ti.u8, ndim=3)):
    h = out.shape[0]
    for x, y in ti.ndrange(out.shape[1], h):         # (in the input's order: 3x numpy's speed)
        for c in ti.static(range(3)):
            out[h - 1 - y, x, c] = ti.cast(ti.min(ti.max(img[x, y, c], 0.0), 1.0) * 255.0 + 0.5, ti.u8)


def make_renderer(frame, width, height, choice="auto", log=sys.stderr, previous=None):
    """GGUI offscreen where Vulkan works, else the software rasterizer; says which one ran.
    A `previous` GGUI renderer (a replay that reset or switched scene) lends its window: a
    second offscreen GGUI window in one process crashes taichi 1.7.4."""
    if isinstance(previous, GGUIRenderer):
        return GGUIRenderer(frame, width, height, window=previous.window)
    if choice in ("auto", "ggui"):
        try:
            r = GGUIRenderer(frame, width, height)
            print(f"renderer: ggui (Vulkan, offscreen) {width}x{height}", file=log)
            return r
        except RuntimeError as e:
            if choice == "ggui":
                raise RendererUnavailable(f"--renderer ggui: no Vulkan device ({e})") from None
            print(f"renderer: software (no Vulkan: {e}) {width}x{height}", file=log)
    else:
        print(f"renderer: software {width}x{height}", file=log)
    return SoftwareRenderer(frame, width, height)


class RendererUnavailable(RuntimeError):
    pass
