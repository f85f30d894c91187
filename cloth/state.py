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
        self._src = g.field(ti.i32, COPY_BATCH)            # parent, copy index pairs
        self._dst = g.field(ti.i32, COPY_BATCH)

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
        """Every kept field: children[k] takes parents[k]'s value (after a split)."""
        parents, children = np.asarray(parents, np.int32), np.asarray(children, np.int32)
        for b in range(0, len(parents), COPY_BATCH):
            k = min(COPY_BATCH, len(parents) - b)
            self._src.from_numpy(pad_to(parents[b:b + k], COPY_BATCH))
            self._dst.from_numpy(pad_to(children[b:b + k], COPY_BATCH))
            for f in self.kept:
                copy_rows(f, self._src, self._dst, k)


COPY_BATCH = 1024


def pad_to(a, n):
    out = np.zeros(n, np.int32)
    out[: len(a)] = a
    return out


@ti.kernel
def copy_rows(f: ti.template(), src: ti.template(), dst: ti.template(), count: ti.i32):
    ti.loop_config(serialize=True)       # a copy of a copy must follow its parent's
    for k in range(count):
        f[dst[k]] = f[src[k]]
