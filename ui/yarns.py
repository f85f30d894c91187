"""Yarns (the threads of a woven cloth, Metaaphanon et al. 2009) drawn as tubes along Catmull-Rom
curves through chains of particles, as one plain triangle mesh for either renderer.

The curve is Catmull-Rom's spline (Catmull and Rom 1974) with the centripetal parametrisation,
knot intervals |P_i+1 - P_i|^0.5, which never forms cusps or self-intersections within a segment
(Yuksel, Schaefer and Keyser 2011). Each segment is the cubic of the Barry-Goldman pyramid,
written as a Hermite cubic with the pyramid's end tangents, so that all segments are evaluated
at once by one matrix product (tests/test_yarns.py checks it against the pyramid itself).

Vertex layout: rings chain after chain, (k - 1) * samples + 1 for a chain of k particles, and
vertex (ring r, side j) is j * rings + r (side-major, so the tubes are built by broadcasting)."""
import numpy as np

ALPHA = 0.5         # centripetal (0 would be uniform Catmull-Rom, 1 chordal)
EPS = 1e-6          # floor of a knot interval: coincident particles give no NaN
TINY = 1e-30        # floor of squared lengths before normalising


def _unit(v):       # v: (3, n)
    return v / np.sqrt(np.maximum((v * v).sum(0), TINY))


def _cross(a, b):   # (3, n) each
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _dot(a, b):
    return (a * b).sum(0)


def _cat(parts, shape=0, dtype=np.int64):
    return np.concatenate(parts).astype(dtype) if parts else np.zeros(shape, dtype)


class YarnMesh:
    """Tubes of radius `radius` along centripetal Catmull-Rom curves through chains of particles."""

    def __init__(self, chains, kinds, colors, samples=4, sides=6):
        self.samples, self.sides = samples, sides
        colors = np.asarray(colors, np.float32).reshape(2, 3)
        # every chain at once (a loop over chains cost 30 us a chain, most of a rebuild)
        c = _cat([np.asarray(ch, np.int64) for ch in chains])
        k = np.array([len(ch) for ch in chains], np.int64)
        assert (k >= 2).all(), "a chain needs two particles"
        kinds = np.asarray(kinds, np.int64)
        start = np.cumsum(k) - k                        # each chain's first particle in c
        # the chain's points with a phantom at either end, each as 2 x[a] - x[b]: a == b for
        # a particle, the reflections 2 p0 - p1 and 2 p_k-1 - p_k-2 for the phantoms
        ext_start = np.cumsum(k + 2) - (k + 2)
        mid = np.arange(len(c)) + np.repeat(ext_start + 1 - start, k)
        self.ea = np.zeros(int((k + 2).sum()), np.int64)
        self.ea[mid] = c
        self.eb = self.ea.copy()
        first, last = ext_start, ext_start + k + 1
        self.ea[first], self.ea[last] = c[start], c[start + k - 1]
        self.eb[first], self.eb[last] = c[start + 1], c[start + k - 2]
        # segment i of a chain: control points e0 + 0..3 of its extended points
        seg_start = np.cumsum(k - 1) - (k - 1)
        n_seg = int((k - 1).sum())
        e0 = np.repeat(ext_start, k - 1) + np.arange(n_seg) - np.repeat(seg_start, k - 1)
        # rings along a chain: u = s / samples of each segment, then u = 1 of the last
        R = (k - 1) * samples + 1
        local = np.arange(int(R.sum())) - np.repeat(np.cumsum(R) - R, R)
        seg_local = np.minimum(local // samples, np.repeat(k - 2, R))
        smp = local - seg_local * samples
        seg = seg_local + np.repeat(seg_start, R)
        ring_colour = colors[np.repeat(kinds, R)] if len(kinds) else np.zeros((0, 3), np.float32)
        self.e0 = e0 + np.arange(4)[:, None]                      # (4, segments)
        # the curve is sampled at u = 0, 1/samples, ..., 1 of every segment: U holds the powers
        # of u (rows 0..samples) and their derivatives (the next samples + 1 rows)
        # (a fifth column adds 1e-4 of the chord P3 - P0 to the derivative: invisible, but it
        # gives a tangent where particles coincide and the curve stands still)
        u = np.arange(samples + 1)[:, None] / samples
        e = np.arange(4)
        self.U = np.block([[u ** e, 0 * u], [e * u ** np.maximum(e - 1, 0), 1e-4 + 0 * u]]
                          ).astype(np.float32)
        self.order = smp * n_seg + seg                        # ring -> column of U K
        self.rings = n = len(self.order)
        self.vertex_count = n * sides
        self.first = np.append(True, smp[:-1] == samples)[:n]   # a chain's first ring
        self.start = np.maximum.accumulate(np.where(self.first, np.arange(n), 0))
        # two triangles per side between consecutive rings of a chain, wound outward (a ring's
        # vertices turn counter-clockwise about the tangent)
        r = np.flatnonzero(~np.append(self.first[1:], True))   # rings followed by one of theirs
        j = np.arange(sides)[:, None]
        a, b = j * n + r, (j + 1) % sides * n + r
        self.triangles = np.stack([a, b, a + 1, b, b + 1, a + 1], -1).reshape(-1, 3).astype(
            np.int32)
        self.colors = np.tile(ring_colour.astype(np.float32), (sides, 1))
        th = 2 * np.pi * np.arange(sides) / sides
        self.cos = np.cos(th).astype(np.float32)[:, None, None]
        self.sin = np.sin(th).astype(np.float32)[:, None, None]

    def curve(self, x):
        """The curve's points and derivatives at the rings, both (3, rings)."""
        x = np.asarray(x, np.float32)
        ext = (2 * np.take(x, self.ea, 0) - np.take(x, self.eb, 0)).T      # (3, chain points)
        dd = np.diff(ext, axis=1)
        dt = np.maximum(_dot(dd, dd) ** (ALPHA / 2), EPS)   # knot intervals |P_i+1 - P_i|^alpha
        p0, p1, p2, p3 = np.take(ext, self.e0, 1).transpose(1, 0, 2)     # (3, segments) each
        d0, d1, d2 = np.take(dt, self.e0[:3])
        # the pyramid's tangents at P1 and P2 (times d1, for u = (t - t1) / d1 in [0, 1]),
        # e.g. Yuksel et al. 2011 (or any non-uniform Catmull-Rom derivation)
        m1 = d1 * ((p1 - p0) / d0 - (p2 - p0) / (d0 + d1) + (p2 - p1) / d1)
        m2 = d1 * ((p2 - p1) / d1 - (p3 - p1) / (d1 + d2) + (p3 - p2) / d2)
        # Hermite cubic P1 + m1 u + b u^2 + a u^3
        k = np.stack([p1, m1, 3 * (p2 - p1) - 2 * m1 - m2, 2 * (p1 - p2) + m1 + m2, p3 - p0])
        # (einsum, not matmul: BLAS threads stall when the simulation keeps the other cores busy)
        g = np.einsum("rk,kn->rn", self.U, k.reshape(5, -1)).reshape(2, self.samples + 1, 3, -1)
        g = g.transpose(0, 2, 1, 3).reshape(2, 3, -1)
        return np.take(g, self.order, 2)

    def vertices(self, x, radius):
        """Positions and normals of the tubes' vertices, both (vertex_count, 3) float32."""
        if self.vertex_count == 0:
            return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32)
        c, tan = self.curve(x)
        tan[0] += 1e-12                 # and e_x where four particles coincide
        tan = _unit(tan)
        # a reference normal per ring, never degenerate: tangent x e_y unless the tangent is
        # near e_y, then tangent x e_x
        z = np.zeros_like(tan[0])
        up = np.abs(tan[1]) < 0.9
        n0 = _unit(np.where(up, np.stack([-tan[2], z, tan[0]]), np.stack([z, tan[2], -tan[1]])))
        b0 = _cross(tan, n0)
        # parallel transport (a rotation-minimising frame): carry ring r-1's reference normal to
        # ring r by the smallest rotation taking tangent r-1 to tangent r (Rodrigues), measure
        # its angle from ring r's own reference normal and add the angles up along each chain
        ta, tb, v = tan[:, :-1], tan[:, 1:], n0[:, :-1]
        k, cs = _cross(ta, tb), _dot(ta, tb)
        rv = v * cs + _cross(k, v) + k * (_dot(k, v) / np.maximum(1 + cs, 1e-6))
        delta = np.zeros(self.rings)
        delta[1:] = np.arctan2(_dot(rv, b0[:, 1:]), _dot(rv, n0[:, 1:]))
        delta[self.first] = 0
        phi = np.cumsum(delta)
        phi = (phi - phi[self.start]).astype(np.float32)
        cp, sp = np.cos(phi), np.sin(phi)
        c, nn, bb = np.stack([c, cp * n0 + sp * b0, cp * b0 - sp * n0]).transpose(0, 2, 1).copy()
        # side-major broadcasts, in place (temporaries of this size cost more than the sums)
        nrm = np.multiply(self.cos, nn)
        pos = np.multiply(self.sin, bb)
        nrm += pos
        np.multiply(nrm, np.float32(radius), out=pos)
        pos += c
        return pos.reshape(-1, 3), nrm.reshape(-1, 3)


WARP, WEFT = (0.96, 0.90, 0.72), (0.16, 0.30, 0.78)    # the two threads' colours (cream, blue)


def thread_chains(top, a, b, show):
    """The thread pieces of a grid cloth to draw: (chains, kinds). A warp thread is a grid column
    (its structural springs along i), a weft thread a row (along j); a piece runs over
    consecutive segments with `show` set whose current ends (a, b: the springs' ends now, for
    the springs as built) meet, so a segment re-pointed to a weft particle (fraying) or to a
    split copy chains with its neighbours only where they share that particle."""
    n = top.n
    a0, b0 = top.springs[:, 0], top.springs[:, 1]
    structural = np.nonzero((top.family == 0) & show[: len(a0)])[0]
    chains, kinds = [], []
    for kind, weft in ((0, False), (1, True)):
        sel = structural[((a0[structural] // n) == (b0[structural] // n)) == weft]
        if not len(sel):
            continue
        lo = np.minimum(a0[sel], b0[sel])
        line, pos = (lo // n, lo % n) if weft else (lo % n, lo // n)
        order = np.lexsort((pos, line))
        sel, line, pos = sel[order], line[order], pos[order]
        flip = a0[sel] > b0[sel]                    # the end at the lower grid position first
        first = np.where(flip, b[sel], a[sel])
        last = np.where(flip, a[sel], b[sel])
        cut = np.nonzero((np.diff(line) != 0) | (np.diff(pos) != 1) | (last[:-1] != first[1:]))[0] + 1
        for f, l in zip(np.split(first, cut), np.split(last, cut)):
            chains.append(np.concatenate([f, l[-1:]]).astype(np.int64))
            kinds.append(kind)
    return chains, kinds
