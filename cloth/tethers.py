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

BLOCK = 64              # tethers to a block of the cut's box tree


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
        # a one-level box tree: tethers ordered by anchor, then as built (on a sheet hung by an
        # edge, a block is a piece of one column), BLOCK to a block, each block's boxes'
        # union; a cut tests the blocks' boxes first (testing every tether's box cost 1.4 ms
        # a split at 128 x 128, a third of a tear event's time)
        order = np.argsort(self.anchor0, kind="stable")
        self.order = order[self.anchor0[order] >= 0]
        starts = np.arange(0, len(self.order), BLOCK)
        self.block_lo, self.block_hi = np.zeros((0, 3)), np.zeros((0, 3))
        if len(starts):
            self.block_lo = np.minimum.reduceat(self.lo[self.order], starts)
            self.block_hi = np.maximum.reduceat(self.hi[self.order], starts)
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
        if not len(splits) or not len(self.order):
            return []
        q = self.rest[self.root[[parent for parent, _ in splits]]]          # (k, 3)
        # a segment can pass within a spacing of q only if q lies in its grown box, and so
        # in its block's
        hit = ((q[:, None, :] >= self.block_lo[None]) & (q[:, None, :] <= self.block_hi[None])).all(-1)
        ks, bs = np.nonzero(hit)
        if not len(bs):
            return []
        span = np.arange(BLOCK)
        ms = (bs[:, None] * BLOCK + span).ravel()                           # (pair, tether)
        ks = np.repeat(ks, BLOCK)
        keep = ms < len(self.order)
        ms, ks = self.order[ms[keep]], ks[keep]
        c = q[ks]
        keep = (self.length[ms] > 0) & (c >= self.lo[ms]).all(1) & (c <= self.hi[ms]).all(1)
        ms, c = ms[keep], c[keep]
        if not len(ms):
            return []
        a, d = self.rest[ms], self.seg[ms]
        t = np.clip(((c - a) * d).sum(1) / np.maximum((d * d).sum(1), 1e-300), 0.0, 1.0)
        near = np.linalg.norm(a + t[:, None] * d - c, axis=1) < self.spacing
        out = np.unique(ms[near]).tolist()
        self.length[out] = 0.0
        self.anchor[out] = -1
        return out
