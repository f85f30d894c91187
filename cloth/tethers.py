"""Long-range attachments (Kim, Chentanez and Mueller 2012): each particle is tethered to its
nearest pin (by rest distance: the geodesic on the flat sheet as built) and may not move
farther from it than that distance. A soft solver (XPBD at few substeps) then keeps a hung
sheet its length, and a pull stretches the springs at the hand instead of the whole column
above it. A tear cuts every tether whose rest segment passes within a grid spacing of a split
vertex, so a piece torn free falls.

This holds the numpy side, shared by both paths: which particles are tethered, to what and how
far; Physics (the step-by-step path) and Lanes keep field copies and drop the tethers `cut`
returns."""
import numpy as np


class Tethers:
    def __init__(self, top, capacity, spacing):
        self.rest = top.rest
        self.spacing = spacing
        pins = np.flatnonzero(top.pinned)
        self.capacity = capacity
        P = len(top.rest)
        self.anchor0 = np.full(P, -1, np.int64)
        self.length0 = np.zeros(P)
        if len(pins):
            for lo in range(0, P, 4096):            # (P, pins) distances, a block at a time
                d = np.linalg.norm(top.rest[lo:lo + 4096, None, :] - top.rest[None, pins, :], axis=2)
                k = d.argmin(1)
                self.anchor0[lo:lo + 4096] = pins[k]
                self.length0[lo:lo + 4096] = d[np.arange(len(k)), k]
        self.length0[top.pinned] = 0.0
        self.anchor0[top.pinned] = -1
        # each tether's rest segment and its box grown by a spacing: fixed, so cut reads them
        self.seg = top.rest[np.maximum(self.anchor0, 0)] - top.rest
        ends = top.rest + self.seg
        self.lo = np.minimum(top.rest, ends) - spacing
        self.hi = np.maximum(top.rest, ends) + spacing
        self.reset()

    def reset(self):
        """Every tether as built; split copies have none (their parents' may be cut)."""
        P = len(self.rest)
        self.anchor = np.full(self.capacity, -1, np.int64)
        self.anchor[:P] = self.anchor0
        self.length = np.zeros(self.capacity)
        self.length[:P] = self.length0
        self.root = np.arange(self.capacity)     # a copy's grid particle (its rest position)

    def cut(self, splits):
        """The tethers a tear's splits (parent, copy) cut: those whose rest segment from particle
        to anchor passes within a spacing of a split vertex. Returns the particles cut,
        sorted. (All splits at once: a tether one split cuts, a later one would too.)"""
        for parent, child in splits:
            self.root[child] = self.root[parent]
        live = np.flatnonzero(self.length > 0)
        if not len(live) or not len(splits):
            return []
        q = self.rest[self.root[[parent for parent, _ in splits]]]          # (k, 3)
        # a segment can pass within a spacing of q only if q lies in its grown box
        box = ((q[:, None, :] >= self.lo[live][None]) & (q[:, None, :] <= self.hi[live][None])).all(-1)
        ks, ms = np.nonzero(box)                                            # (k, m) pairs
        if not len(ms):
            return []
        a, d, c = self.rest[live[ms]], self.seg[live[ms]], q[ks]
        t = np.clip(((c - a) * d).sum(1) / np.maximum((d * d).sum(1), 1e-300), 0.0, 1.0)
        near = np.linalg.norm(a + t[:, None] * d - c, axis=1) < self.spacing
        out = np.unique(live[ms[near]]).tolist()
        self.length[out] = 0.0
        self.anchor[out] = -1
        return out
