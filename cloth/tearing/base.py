"""The tear-model interface. A tear model
  1. finds candidates from the state: `find_pass`, the last pass of a substep (a ti.func, so it
     runs inside the substep's one kernel launch); by default the structural and shear springs
     still stretched past tear_strain after Provot's limit (the load it could not take);
  2. applies a change to the model: `apply(n)`, given the candidates' count, edits the topology
     in the model's spare slots and returns a Change (or None);
  3. lets the simulation tell the state and the solvers (Simulation.notify_model_changed, as
     Newton's notify_model_changed does): split particles inherit every per-particle state
     field, solvers drop what they cached about the topology.
"""
from dataclasses import dataclass, field

import numpy as np
import taichi as ti

from ..model import Family

CANDIDATE_CAPACITY = 4096       # candidates one substep can report


@dataclass
class Change:
    """What a tear did to the model: particle copies made (parent, copy), in creation order;
    the springs whose ends or life changed, or that were made."""
    splits: list = field(default_factory=list)
    breaks: int = 0
    springs: set = field(default_factory=set)
    tethers_cut: list = field(default_factory=list)     # particles whose tether it cut
    moves: tuple = ()           # (particles, positions (k, 3)) set after the copies (fraying)
    detached: set = field(default_factory=set)          # springs a fast path must read one by one


@ti.data_oriented
class TearModel:
    """What the lanes, the simulation and the window read of a tear model:
    - numpy mirrors of the springs' topology, set by reset() and kept by every edit, read
      instead of copying the fields (Lanes.sync, Cloth.yarn_segments): `ends` (S, 2), `alive`
      (S,); `kind` (per spring: fraying's YARN marks, or None) and `triangle_alive` (per
      triangle: drawn, or None for all; breaking and fraying drop some);
    - `breaks`, the springs broken so far (the `torn` stats column; a Change's `breaks` is
      what one edit broke), `stats()` and `yarn_particles()`;
    - the candidate buffer, written only through start_candidates and add_candidate (by
      find_pass, the lanes' search and XPBD's force test), read by apply(n)."""
    kind = None
    triangle_alive = None

    def __init__(self, model, state, params, hand, g):
        self.model, self.state, self.params, self.hand = model, state, params, hand
        self.candidate_capacity = CANDIDATE_CAPACITY
        self.cand = g.field(ti.i32, self.candidate_capacity)
        self.cand_strain = g.field(model.real, self.candidate_capacity)
        self.n_cand = g.field(ti.i32, ())
        self.breaks = 0             # springs broken so far
        self.on_change = None       # the simulation's notify_model_changed, for edits made by hand
        self.ends = self.alive = None   # the springs' mirrors: reset() sets them

    def read_candidates(self, n, positions=False):
        """The first n candidates' springs and strains, and with `positions` every slot's
        position (a scratch copy the edit may write), in one launch (three to_numpy calls, a
        launch each, were a third of a tear event's launches on a 128 x 128 cloth). Slots past
        the live particles are not read: an edit writes its copies' positions first."""
        n = max(0, min(n, self.candidate_capacity))
        cand = np.empty(max(n, 1), np.int32)
        strain = np.empty(max(n, 1), self.model.np_real)
        x = np.zeros((self.state.capacity if positions else 1, 3), self.model.np_real)
        self._read(cand, strain, x, positions)
        return cand[:n], strain[:n], (x if positions else None)

    @ti.kernel
    def _read(self, cand: ti.types.ndarray(), strain: ti.types.ndarray(),
              x: ti.types.ndarray(), positions: ti.template()):
        ti.loop_config(serialize=True)      # a parallel loop's dispatch costs more than these
        for k in range(cand.shape[0]):
            cand[k], strain[k] = self.cand[k], self.cand_strain[k]
        if ti.static(positions):
            ti.loop_config(serialize=True)
            for p in range(self.model.live_particles[None]):
                for c in ti.static(range(3)):
                    x[p, c] = self.state.x[p][c]

    @ti.func
    def find_pass(self):
        """Structural and shear springs still stretched past tear_strain at the end of the
        substep: Provot's limit could not pull them back, so they are overloaded."""
        m = self.model
        x = ti.static(self.state.x)
        self.start_candidates()
        eps = self.params.tear_strain[None]
        ti.loop_config(serialize=m.loops.light)
        for s in range(m.live_springs[None]):
            if eps > 0 and m.spring_alive[s]:
                t = self.threshold(s, eps)
                L = m.spring_L[s]
                d = x[m.spring_a[s]] - x[m.spring_b[s]]
                lim = (1.0 + t) * L
                if t > 0 and d.dot(d) > lim * lim:     # e > t without a root for those that pass
                    self.add_candidate(s, d.norm() / L - 1.0)
        return self.n_cand[None]

    @ti.func
    def start_candidates(self):
        self.n_cand[None] = 0

    @ti.func
    def add_candidate(self, s, key):
        """Spring s is a candidate, `key` its badness (strain, or force over its threshold):
        apply() breaks the worst first. Safe in parallel loops; past the capacity it is
        counted, not kept (read_candidates reads at most the capacity)."""
        k = ti.atomic_add(self.n_cand[None], 1)
        if k < self.candidate_capacity:
            self.cand[k], self.cand_strain[k] = s, key

    @ti.func
    def threshold(self, s, eps):
        """The strain past which live spring s is a candidate, 0 for never: tear_strain for
        the structural and shear springs (fraying gives its yarns and bindings their own)."""
        return ti.select(self.model.spring_family[s] < Family.BEND, eps, 0.0 * eps)

    @ti.kernel
    def find(self) -> ti.i32:
        return self.find_pass()

    def reset(self):
        """After the model's reset (the topology as built): forget every tear."""
        self.breaks = 0

    def stats(self):
        """More --stats keys (fraying's yarn counts)."""
        return {}

    def yarn_particles(self):
        """Particles picked by their thread rather than a triangle (fraying's)."""
        return ()

    def share(self, springs):
        """The springs' shares of their edges (model.spring_share) from the model's mirror
        where it keeps one; breaking never splits an edge: 1."""
        return np.ones(len(springs))

    def apply(self, n_candidates):
        """Edit the model for up to n candidates; returns a Change or None."""
        raise NotImplementedError

    def cut_springs(self, springs):
        """Break these springs whatever their strain (the app's cut tool); a Change or None."""
        raise NotImplementedError
