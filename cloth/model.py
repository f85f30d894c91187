"""What stays fixed after building (the model, as in Newton's Model): rest state, springs and
their families and colours, per-particle adjacency, triangles, masses, colliders, and the
features a scene compiles. Tear models edit the topology part in place, in spare slots
allocated here once, and say so through Simulation.notify_model_changed.
"""
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import taichi as ti


class Family(IntEnum):
    """Spring families (Provot 1995), each with its own stiffness."""
    STRUCTURAL = 0      # axis neighbours
    SHEAR = 1           # diagonals
    BEND = 2            # two apart
    BIND = 3            # fraying: warp to weft at a crossing (Metaaphanon et al. 2009)


IN_PLANE = (Family.STRUCTURAL, Family.SHEAR)      # the springs Provot limits and tearing breaks

# On the CPU backend each parallel loop costs a thread-pool round trip (about 0.1 ms measured
# on the 2-core CI machine), more than a light loop over thousands of particles takes serially.
# Loops run serially below these sizes; on a GPU they always run in parallel.
PARALLEL_MIN_HEAVY = 2048      # loops that gather over springs (per-element work ~ 12 springs)
PARALLEL_MIN_LIGHT = 65536     # loops with a few flops per element
PARALLEL_MIN_LANES = 65536     # lane substeps (solvers/lanes.py): below, a whole frame runs serially


@dataclass(frozen=True)
class Features:
    """What a scene uses; each one off is compiled out of the kernels (ti.static)."""
    wind: bool
    drag: bool
    quadratic_drag: bool
    strain_limit: bool
    ground: bool
    spheres: int
    boxes: int
    tearing: bool
    membrane: bool = False      # spring stiffness on the membrane rule (physics.spring_stiffness)
    tethers: bool = False       # long-range attachments to the pins (cloth/tethers.py)
    self_collision: bool = False    # the cloth against itself (cloth/selfcollision.py)

    @classmethod
    def of(cls, scene, interactive=False, top=None):
        """interactive: the app compiles wind and tearing into every scene, so that their
        sliders act at once; a value of 0 then skips the work at run time."""
        from .physics import membrane
        from .solvers import tears_on_force
        return cls(wind=interactive or (any(c != 0 for c in scene.wind) and scene.wind_coeff > 0),
                   drag=scene.drag > 0, quadratic_drag=scene.drag_model == "quadratic",
                   strain_limit=scene.strain_limit > 0 and scene.strain_iters > 0,
                   ground=scene.ground is not None, spheres=len(scene.spheres),
                   boxes=len(scene.boxes),
                   tearing=interactive or scene.tear_strain > 0 or tears_on_force(scene),
                   membrane=top is not None and membrane(scene, top),
                   tethers=bool(scene.tethers) and top is not None and bool(top.pinned.any()),
                   self_collision=bool(scene.self_collision))

    @property
    def colliders(self):
        return bool(self.ground or self.spheres or self.boxes)


@dataclass(frozen=True)
class Loops:
    """Which loops run serially (see PARALLEL_MIN_*): small cloths on the CPU."""
    heavy: bool
    light: bool
    colours: bool
    lanes: bool


@ti.data_oriented
class Model:
    """Topology and rest state in Taichi fields. `spring_lists`: per-spring fields and
    per-particle spring lists exist (Provot's sweeps, tearing, the implicit solvers and XPBD read
    them); a grid without them keeps its springs in the stencil alone."""

    def __init__(self, scene, top, real, features, spring_lists, grid, g):
        self.scene, self.top, self.real, self.features = scene, top, real, features
        P0, S0, T = len(top.rest), len(top.springs), len(top.triangles)
        self.particle_count, self.spring_count, self.triangle_count = P0, S0, T
        # Tearing adds particles (split vertices) and springs (twins along a new boundary)
        # into spare slots allocated here, once.
        spare = scene.tear_capacity if features.tearing else 0.0
        P, S = P0 + int(np.ceil(spare * P0)), S0 + int(np.ceil(spare * S0))
        self.capacity, self.spring_capacity = P, S
        self.spring_lists = spring_lists
        # every grid has its stencil; a grid that can tear reads it only while intact
        self.grid_stencil = stencil_of(top) if grid else None

        self.w = g.field(real, P)            # inverse mass (1/kg); 0 = pinned
        self.m = g.field(real, P)            # mass (kg)
        self.live_particles = g.field(ti.i32, ())
        self.intact = g.field(ti.i32, ())    # 1 until the first tear: the stencil describes the springs

        # Springs: ends, rest length (m), family; `alive` lets tearing cut them.
        Sf = max(1, S) if spring_lists else 1
        self.live_springs = g.field(ti.i32, ())
        self.spring_a = g.field(ti.i32, Sf)
        self.spring_b = g.field(ti.i32, Sf)
        self.spring_L = g.field(real, Sf)
        self.spring_family = g.field(ti.i32, Sf)
        self.spring_alive = g.field(ti.i32, Sf)
        # the part of its edge a spring stands for: 1, or 1/2 on each side of a torn edge
        # (a vertex split's twin and its original share the edge's k and kd)
        self.spring_share = g.field(real, Sf if features.tearing else 1)
        # colour ranges: structural and shear first (Provot visits those), then bend (XPBD
        # visits all)
        self.all_colours = list(top.colours) + list(top.bend_colours or [])
        self.colour_count = len(top.colours)
        self.colour_begin = g.field(ti.i32, max(1, len(self.all_colours)))
        self.colour_end = g.field(ti.i32, max(1, len(self.all_colours)))

        # Per-particle adjacency, for gathers without float atomics (deterministic).
        deg = np.bincount(top.springs.ravel(), minlength=P) if S0 else np.zeros(P, int)
        self.max_springs = max(1, int(deg.max()) if P else 1) + (4 if spare else 0)
        self.adj = g.field(ti.i32, (P if spring_lists else 1, self.max_springs))  # 2s+end
        tdeg = np.bincount(top.triangles.ravel(), minlength=P) if T else np.zeros(P, int)
        self.max_tris = max(1, int(tdeg.max()) if T else 1)
        self.vt = g.field(ti.i32, (P, self.max_tris))           # incident triangles, -1 empty
        self.tri = g.field(ti.i32, max(1, 3 * T))               # flat, as GGUI wants indices
        self.base_color = g.vector(3, ti.f32, P)

        f = features
        self.sphere_c = g.vector(3, real, max(1, f.spheres))
        self.sphere_r = g.field(real, max(1, f.spheres))
        self.box_lo = g.vector(3, real, max(1, f.boxes))
        self.box_hi = g.vector(3, real, max(1, f.boxes))
        self.ground_y = g.field(real, ())

        arch = ti.lang.impl.current_cfg().arch
        self.cpu = arch in (ti.x64, ti.arm64)
        widest = max([e - b for b, e in self.all_colours] or [0])
        self.loops = Loops(heavy=self.cpu and P < PARALLEL_MIN_HEAVY,
                           light=self.cpu and max(P, S) < PARALLEL_MIN_LIGHT,
                           colours=self.cpu and widest < PARALLEL_MIN_LIGHT,
                           lanes=P < PARALLEL_MIN_LANES)

    @property
    def np_real(self):
        return np.float64 if self.real == ti.f64 else np.float32

    @property
    def n(self):
        return self.top.n

    def reset(self):
        """The topology as built (undoes every tear)."""
        top, sc = self.top, self.scene
        P, S, real = self.capacity, self.spring_capacity, self.np_real
        self.m.from_numpy(pad(top.mass, P).astype(real))
        self.w.from_numpy(pad(np.where(top.pinned, 0.0, 1.0 / top.mass), P).astype(real))
        self.live_particles[None] = self.particle_count
        self.live_springs[None] = self.spring_count
        if self.spring_count and self.spring_lists:
            self.spring_a.from_numpy(pad(top.springs[:, 0], S).astype(np.int32))
            self.spring_b.from_numpy(pad(top.springs[:, 1], S).astype(np.int32))
            self.spring_L.from_numpy(pad(top.rest_length, S).astype(real))
            self.spring_family.from_numpy(pad(top.family, S).astype(np.int32))
            self.spring_alive.from_numpy(pad(np.ones(self.spring_count, np.int32), S))
            if self.features.tearing:
                self.spring_share.fill(1.0)
        for c, (b, e) in enumerate(self.all_colours):
            self.colour_begin[c], self.colour_end[c] = b, e
        if self.spring_lists:
            self.adj.from_numpy(adjacency(top.springs, P, self.max_springs, encode_end=True))
        self.vt.from_numpy(adjacency(top.triangles, P, self.max_tris, encode_end=False))
        if self.triangle_count:
            self.tri.from_numpy(top.triangles.ravel().astype(np.int32))
        for i, s in enumerate(sc.spheres):
            self.sphere_c[i], self.sphere_r[i] = s.center, s.radius + sc.thickness
        for i, b in enumerate(sc.boxes):
            self.box_lo[i] = [c - sc.thickness for c in b.lo]
            self.box_hi[i] = [c + sc.thickness for c in b.hi]
        self.ground_y[None] = (sc.ground or 0.0) + sc.thickness
        self.base_color.from_numpy(pad(checker(top), P))
        self.intact[None] = 1

    def springs(self):
        """Live spring slots as numpy: ends a, b, rest length L (float64), family, alive."""
        if not self.spring_lists:
            top = self.top
            return (top.springs[:, 0], top.springs[:, 1], top.rest_length, top.family,
                    np.ones(len(top.springs), bool))
        S = self.live_springs[None]
        return (self.spring_a.to_numpy()[:S], self.spring_b.to_numpy()[:S],
                self.spring_L.to_numpy()[:S].astype(np.float64),
                self.spring_family.to_numpy()[:S], self.spring_alive.to_numpy()[:S] == 1)

    def shares(self):
        """Each live spring's share of its edge (see spring_share), float64."""
        S = self.live_springs[None] if self.spring_lists else self.spring_count
        if not self.features.tearing:
            return np.ones(S)
        return self.spring_share.to_numpy()[:S].astype(np.float64)

    @ti.func
    def share(self, s):
        """Spring s's share of its edge: its k and kd are scaled by it (1 without tearing)."""
        r = self.real(1.0)
        if ti.static(self.features.tearing):
            r = self.spring_share[s]
        return r


def stencil_of(top):
    """(di, dj, family, rest length) of every spring a grid particle has, from the grid
    builder's own springs (so both paths see the same springs)."""
    n, out = top.n, []
    a, b = top.springs[:, 0], top.springs[:, 1]
    L = top.rest_length
    for fam in Family:
        sel = top.family == fam
        d = np.stack([b[sel] // n - a[sel] // n, b[sel] % n - a[sel] % n], 1)
        for di, dj in sorted({tuple(int(c) for c in row) for row in d}):
            k = np.nonzero(sel)[0][(d[:, 0] == di) & (d[:, 1] == dj)][0]
            out += [(di, dj, int(fam), float(L[k])), (-di, -dj, int(fam), float(L[k]))]
    return tuple(out)


def pad(a, n):
    """a with zero rows appended up to n rows (spare capacity)."""
    a = np.asarray(a)
    out = np.zeros((n,) + a.shape[1:], a.dtype)
    out[: len(a)] = a
    return out


def adjacency(elements, count, width, encode_end):
    """Per-particle list of incident elements (springs or triangles), -1 padded.
    Springs are encoded 2*s + end so a gather knows which end it is."""
    out = np.full((count, width), -1, np.int32)
    if len(elements) == 0:
        return out
    k = elements.shape[1]
    owner = elements.ravel()
    ids = np.repeat(np.arange(len(elements)), k)
    ends = np.tile(np.arange(k), len(elements))
    code = 2 * ids + ends if encode_end else ids
    order = np.argsort(owner, kind="stable")
    owner, code = owner[order], code[order]
    first = np.searchsorted(owner, np.arange(count))
    slot = np.arange(len(owner)) - first[owner]
    out[owner, slot] = code
    return out


def checker(top):
    """Checker colours by grid cell, as in Taichi's cloth example (4 x 4 cells)."""
    i, j = top.grid_ij[:, 0], top.grid_ij[:, 1]
    even = ((i // 4 + j // 4) % 2 == 0)[:, None]
    return np.where(even, [0.22, 0.72, 0.52], [1.0, 0.334, 0.52]).astype(np.float32)
