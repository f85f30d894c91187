"""Warp's cloth benchmark cloth on Warp's CPU device (bench.warp --warp; needs warp-lang).

The setup of warp/examples/benchmarks/benchmark_cloth.py in Warp's repository, written here (the
wheel does not ship it): a spring pass that adds each damped Hooke force to both ends with
atomics, then a semi-implicit Euler pass that clears the forces, 16 substeps a frame."""
import numpy as np


def cloth_arrays(n, spacing, k, kd, mass):
    """Positions, inverse masses and springs (pairs, rest lengths) of the benchmark's grid:
    structural, shear and bend (two cells along a row or a column) springs, corners (0, 0)
    and (n - 1, 0) fixed."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="xy")       # x along a row
    x = np.stack([i.ravel() * spacing, np.zeros(n * n), j.ravel() * spacing], 1)
    w = np.full(n * n, 1.0 / mass)
    w[[0, n - 1]] = 0.0
    idx = np.arange(n * n).reshape(n, n)        # idx[y, x]
    pairs = []
    for dy, dx in ((0, 1), (0, 2), (1, 0), (2, 0), (1, 1), (1, -1)):     # dy >= 0
        cols_a, cols_b = slice(max(0, -dx), n - max(0, dx)), slice(max(0, dx), n - max(0, -dx))
        a, b = idx[: n - dy, cols_a], idx[dy:, cols_b]
        pairs.append(np.stack([a.ravel(), b.ravel()], 1))
    pairs = np.concatenate(pairs).astype(np.int32)
    rest = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    return x.astype(np.float32), w.astype(np.float32), pairs, rest.astype(np.float32)


class WarpCloth:
    """The benchmark's cloth on Warp's CPU device, stepped a frame at a time (step(), as a
    Cloth, so that bench.common.interleaved can time it between ours)."""

    def __init__(self, wp, n, spacing, k, kd, mass, substeps, fps):
        wp.config.quiet = True
        wp.init()
        self.wp, self.substeps, self.h = wp, substeps, 1.0 / fps / substeps
        self.kernels = _kernels(wp)
        x0, w0, pairs, rest = cloth_arrays(n, spacing, k, kd, mass)
        dev = self.dev = "cpu"
        self.x = wp.array(x0, dtype=wp.vec3, device=dev)
        self.v = wp.zeros(len(x0), dtype=wp.vec3, device=dev)
        self.f = wp.zeros(len(x0), dtype=wp.vec3, device=dev)
        self.w = wp.array(w0, dtype=float, device=dev)
        # per-spring arrays, as the benchmark keeps them (their loads are part of its cost)
        self.pairs = wp.array(pairs.ravel(), dtype=int, device=dev)
        self.rest = wp.array(rest, dtype=float, device=dev)
        self.ks = wp.array(np.full(len(rest), k, np.float32), dtype=float, device=dev)
        self.kd = wp.array(np.full(len(rest), kd, np.float32), dtype=float, device=dev)
        self.springs, self.particles = len(rest), len(x0)

    def step(self):
        """A frame, and the positions back as numpy (the benchmark returns them each frame)."""
        wp, (springs, integrate) = self.wp, self.kernels
        for _ in range(self.substeps):
            wp.launch(springs, dim=self.springs, device=self.dev,
                      inputs=[self.x, self.v, self.pairs, self.rest, self.ks, self.kd, self.f])
            wp.launch(integrate, dim=self.particles, device=self.dev,
                      inputs=[self.x, self.v, self.f, self.w, self.h])
        out = self.x.numpy()
        wp.synchronize()
        return out


def _kernels(wp):
    @wp.kernel
    def spring_forces(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                      pairs: wp.array(dtype=int), rest: wp.array(dtype=float),
                      ks: wp.array(dtype=float), kd: wp.array(dtype=float),
                      f: wp.array(dtype=wp.vec3)):
        s = wp.tid()
        a, b = pairs[2 * s], pairs[2 * s + 1]
        d = x[a] - x[b]
        length = wp.length(d)
        u = d / length
        # F = -ks (|x12| - L) u - kd ((v1 - v2) . u) u on end a, the opposite on end b
        fs = u * (ks[s] * (length - rest[s]) + kd[s] * wp.dot(u, v[a] - v[b]))
        wp.atomic_sub(f, a, fs)
        wp.atomic_add(f, b, fs)

    @wp.kernel
    def semi_implicit_euler(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                            f: wp.array(dtype=wp.vec3), w: wp.array(dtype=float), h: float):
        p = wp.tid()
        g = wp.vec3(0.0, 0.0, 0.0)
        if w[p] > 0.0:          # fixed particles stay
            g = wp.vec3(0.0, -9.81, 0.0)
        v1 = v[p] + (f[p] * w[p] + g) * h
        v[p] = v1
        x[p] = x[p] + v1 * h
        f[p] = wp.vec3(0.0, 0.0, 0.0)

    return spring_forces, semi_implicit_euler
