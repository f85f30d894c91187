"""Topology of a rectangular particle grid (Provot 1995), built with numpy.

Particle (i, j) has index i*n + j. Springs come in three families, each with its own
stiffness: structural (axis neighbours), shear (diagonals), bend (two apart).
Structural and shear springs are ordered in colours: no two springs of one colour share a
particle, so Provot's strain limit can run Gauss-Seidel style, colour after colour, in parallel
without races and with a result that does not depend on thread order.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import Family

STRUCTURAL, SHEAR, BEND = Family.STRUCTURAL, Family.SHEAR, Family.BEND


@dataclass
class Topology:
    rest: np.ndarray          # (P, 3) rest positions (m)
    mass: np.ndarray          # (P,) particle masses (kg)
    pinned: np.ndarray        # (P,) bool
    springs: np.ndarray       # (S, 2) particle indices
    family: np.ndarray        # (S,) Family: STRUCTURAL, SHEAR or BEND
    colours: list             # [(begin, end)] ranges of springs that Provot limiting visits
    triangles: np.ndarray     # (T, 3) particle indices, counter-clockwise seen from +normal
    grid_ij: np.ndarray       # (P, 2) grid coordinates, for colouring and lookup
    n: int = 0
    bend_colours: list = None  # [(begin, end)] of the bend springs (XPBD visits them too)

    @property
    def rest_length(self) -> np.ndarray:
        d = self.rest[self.springs[:, 1]] - self.rest[self.springs[:, 0]]
        return np.linalg.norm(d, axis=1)


def grid(scene, rng=None) -> Topology:
    n, h = scene.n, scene.spacing
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    i, j = i.ravel(), j.ravel()
    origin = np.asarray(scene.origin, float)
    au, av = np.asarray(scene.axis_u, float), np.asarray(scene.axis_v, float)
    if scene.jitter > 0:
        rng = rng or np.random.default_rng(0)
        origin = origin + (rng.random(2) - 0.5) @ np.stack([au, av]) * scene.jitter
    rest = origin + h * (i[:, None] * au + j[:, None] * av)
    idx = lambda a, b: a * n + b  # noqa: E731

    springs, family, colours = [], [], []

    bend_colours = []

    def add(fam, di, dj, parity_axis):
        """All springs (i, j)-(i+di, j+dj), split in two colours by the parity of one index
        (of index // 2 for bend springs, which reach two particles along)."""
        ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        ok = (ii + di >= 0) & (ii + di < n) & (jj + dj >= 0) & (jj + dj < n)
        ii, jj = ii[ok], jj[ok]
        key = ((ii if parity_axis == 0 else jj) // (2 if fam == BEND else 1)) % 2
        for c in (0, 1):
            sel = key == c
            pairs = np.stack([idx(ii[sel], jj[sel]), idx(ii[sel] + di, jj[sel] + dj)], axis=1)
            start = sum(len(s) for s in springs)
            springs.append(pairs)
            family.append(np.full(len(pairs), int(fam)))
            (colours if fam != BEND else bend_colours).append((start, start + len(pairs)))

    add(STRUCTURAL, 1, 0, 0)
    add(STRUCTURAL, 0, 1, 1)
    if scene.ks_shear > 0:
        add(SHEAR, 1, 1, 0)
        add(SHEAR, 1, -1, 0)
    if scene.ks_bend > 0:
        add(BEND, 2, 0, 0)
        add(BEND, 0, 2, 1)
    springs = np.concatenate(springs).astype(np.int32)
    family = np.concatenate(family).astype(np.int32)

    # Two triangles a quad, the same split as Taichi's cloth example.
    qi, qj = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    qi, qj = qi.ravel(), qj.ravel()
    t1 = np.stack([idx(qi, qj), idx(qi + 1, qj), idx(qi, qj + 1)], axis=1)
    t2 = np.stack([idx(qi + 1, qj + 1), idx(qi, qj + 1), idx(qi + 1, qj)], axis=1)
    triangles = np.stack([t1, t2], axis=1).reshape(-1, 3).astype(np.int32)

    pinned = np.zeros(n * n, bool)
    for u, v in scene.pins:
        pinned[idx(round(u * (n - 1)), round(v * (n - 1)))] = True
    for edge in scene.pinned_edges:
        axis, end = (i, j)[edge[0] == "v"], (0 if edge[1] == "0" else n - 1)
        pinned[axis == end] = True
    mass = np.full(n * n, scene.mass / (n * n))
    return Topology(rest, mass, pinned, springs, family, colours, triangles,
                    np.stack([i, j], axis=1).astype(np.int32), n, bend_colours)


def chain(count, length, mass, pinned_first=True, axis=(0.0, -1.0, 0.0)) -> Topology:
    """A 1-D chain of `count` particles joined by structural springs: the closed-form cases
    (one spring, a hanging chain) that validate the integrators and the measurements."""
    axis = np.asarray(axis, float)
    rest = np.arange(count)[:, None] * length * axis
    springs = np.stack([np.arange(count - 1), np.arange(1, count)], axis=1).astype(np.int32)
    even = np.arange(0, count - 1, 2)
    odd = np.arange(1, count - 1, 2)
    springs = np.concatenate([springs[even], springs[odd]])
    colours = [(0, len(even)), (len(even), count - 1)]
    pinned = np.zeros(count, bool)
    pinned[0] = pinned_first
    return Topology(rest, np.full(count, mass, float), pinned, springs,
                    np.zeros(count - 1, np.int32), [c for c in colours if c[1] > c[0]],
                    np.zeros((0, 3), np.int32), np.stack([np.arange(count), np.zeros(count, int)], 1))
