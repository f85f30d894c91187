"""What changes every step (the state): positions and velocities, one field each (a
structure of arrays), and any per-particle history a solver keeps between steps.

A solver that keeps history (BDF2's previous step) registers its fields with
`keep_per_particle`; when a tear model duplicates a particle, Simulation.notify_model_changed
copies every registered field from the parent to the copy, so no solver has to know about
tearing.
"""
import numpy as np
import taichi as ti


@ti.data_oriented
class State:
    def __init__(self, capacity, real, g):
        self.capacity, self.real = capacity, real
        self.x = g.vector(3, real, capacity)         # positions (m)
        self.v = g.vector(3, real, capacity)         # velocities (m/s)
        self.normal = g.vector(3, real, capacity)    # area-weighted normal / 3 (m^2)
        self.kept = [self.x, self.v]                        # copied to a split particle's copy

    def keep_per_particle(self, field):
        """Register a solver's per-particle field (shape (capacity,)) as part of the state."""
        if all(f is not field for f in self.kept):
            self.kept.append(field)
        return field

    def positions(self, live):
        return self.x.to_numpy()[:live]

    def velocities(self, live):
        return self.v.to_numpy()[:live]

    def copy_particles(self, parents, children):
        """Every kept field: children[k] takes parents[k]'s value (after a split), in one
        launch (a launch costs more than the copy: a field each, as before, was most of it)."""
        parents, children = np.asarray(parents, np.int32), np.asarray(children, np.int32)
        if len(parents):
            self._copy(parents, children, len(self.kept))

    def set_positions(self, ids, x):
        """x[ids[k]] = x[k] (numpy), in one launch (a fraying conversion's offsets)."""
        ids = np.asarray(ids, np.int32)
        if len(ids):
            real = np.float64 if self.real == ti.f64 else np.float32
            self._set(ids, np.ascontiguousarray(x, dtype=real))

    @ti.kernel
    def _set(self, ids: ti.types.ndarray(), x: ti.types.ndarray()):
        ti.loop_config(serialize=True)
        for k in range(ids.shape[0]):
            for c in ti.static(range(3)):
                self.x[ids[k]][c] = x[k, c]

    @ti.kernel
    def _copy(self, src: ti.types.ndarray(), dst: ti.types.ndarray(), kept: ti.template()):
        # `kept`, the fields' count, in the kernel's key: a field registered later compiles anew
        ti.loop_config(serialize=True)       # a copy of a copy must follow its parent's
        for k in range(src.shape[0]):
            for f in ti.static(self.kept[:kept]):
                f[dst[k]] = f[src[k]]
