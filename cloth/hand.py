"""The hand (the mouse, or a scene's scripted drag): which particles it holds and where it
moves them. The one source of truth for "what the hand holds": every solver asks `held` and
`goal`, and `inv_mass` gives 0 for a held particle, as for a pin.

A held particle is kinematic: it follows the hand's goal (the grabbed particle's target plus
its offset), moving along a straight line over the frame's substeps."""
import numpy as np
import taichi as ti

from .physics import kinematic

NO_PARTICLE = -1


@ti.data_oriented
class Hand:
    def __init__(self, capacity, real, g):
        self.grabbed = g.field(ti.i32, ())            # the particle under the hand, or -1
        self.held = g.field(ti.i32, capacity)         # 1: moved by the hand
        self.offset = g.vector(3, real, capacity)   # from the hand's goal (m)
        self.target = g.vector(3, real, ())    # the grabbed particle's goal this substep
        self.ids = []
        self._from = self._to = None

    def release(self):
        self.grabbed[None] = NO_PARTICLE
        self.held.fill(0)
        self.ids = []
        self._from = self._to = None

    @property
    def holding(self):
        return bool(self.ids)

    def hold(self, ids, x):
        """Hold particles `ids` (the first is the grabbed one) at their positions x (P, 3)."""
        p = ids[0]
        for q in ids:
            self.held[q] = 1
            self.offset[q] = (x[q] - x[p]).tolist()
        self.ids = list(ids)
        self.grabbed[None] = p
        self._from = self._to = x[p].astype(float)

    def move_to(self, target):
        """Where the grabbed particle must be at the end of the next frame."""
        if self.holding:
            self._to = np.asarray(target, float)

    def start_frame(self):
        """(from, to) of the coming frame, or None when nothing is held."""
        return (self._from, self._to) if self.holding else None

    def at_substep(self, s, substeps):
        """Set the goal for substep s of the frame (linear in time)."""
        a, b = self._from, self._to
        self.target[None] = a + (b - a) * ((s + 1) / substeps)

    def end_frame(self):
        if self.holding:
            self._from = self._to

    # ---- what kernels ask
    @ti.func
    def goal(self, p):
        """Where held particle p must be at the end of this substep."""
        return self.target[None] + self.offset[p]

    @ti.func
    def follow(self, p, x, h):
        """Held particle p, now at x: its x and v at the end of the substep (physics.kinematic)."""
        return kinematic(self.goal(p), x, h)

    @ti.func
    def velocity(self, p, x: ti.template(), h):
        """The velocity that takes held particle p from x[p] onto its goal this substep (the
        implicit solvers' held rows: physics.kinematic's v)."""
        return kinematic(self.goal(p), x[p], h)[1]     # (the goal read first: the same bits)

    @ti.func
    def inv_mass(self, w: ti.template(), p):
        """The inverse mass the solvers use: w[p], or 0 for a held particle (as for a pin)."""
        r = w[p]
        if self.held[p]:
            r = 0.0
        return r

    @ti.func
    def moves_freely(self, w: ti.template(), p):
        """Neither pinned nor held: forces move it."""
        return w[p] > 0 and self.held[p] == 0
