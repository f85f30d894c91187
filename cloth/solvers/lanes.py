"""Symplectic (or explicit) Euler and XPBD on a grid, W particles at a time (SIMD lanes on the
CPU), with the constraints and tears of the step-by-step path: the same passes, in a faster
form.

Taichi's CPU backend compiles one particle per loop iteration and does not vectorise across
iterations, but it does turn arithmetic on a W-wide ti.Vector into W-wide SIMD instructions
(LLVM's SLP vectoriser). So here a loop iteration holds a whole "chunk": lane l of chunk
(ib, j) is grid particle (l*R + ib, j), R = ceil(n / W) rows per lane (rounded up to even, to a
multiple of 4 for XPBD's bend colours). With
rows striped that way, every spring of the grid stencil (di, dj) joins lane l of a chunk to lane
l of chunk (ib + di, j + dj): whole vectors, no shuffles. Only where ib + di leaves [0, R) does
the neighbour sit in the next lane; two ghost chunks above and below (the stencil reaches two
rows) hold those, shifted by one lane, copied in a pass of their own (a constraint colour,
which moves rows between passes, reads its far ends in the next lane directly instead:
Lanes.up). Lanes whose neighbour row lies outside the grid, and columns past its edges, are
masked (multiplied by 0), not branched on, so the loop body stays one block that LLVM can
vectorise.

A substep, in the order of cloth/passes.py:
  integrate   forces (seed eq. 3, 4) and the Euler update per chunk, the hand's particles set
              on its goal, ground and sphere contacts; where the cloth can tear, each stencil
              spring of a chunk a tear has touched multiplied by its alive mask (0 once cut);
              in a serial frame each spring is worked out once and its reaction pushed on to
              the far end's chunk, later in the loop (Newton's third law);
  extras      split copies made by tears live outside the grid ("extras"), and so do the springs
              a split re-pointed or duplicated: a scalar pass adds their forces (as the impulses
              they give under the Euler update) and moves the extras;
  xpbd        (XPBD instead of the springs' forces: integrate predicts with the external
              forces alone) every stencil spring as a compliant constraint, colour by colour in
              the step-by-step path's order, bend springs included, then the extras' springs;
  limit       Provot's limit (Provot 1995), Gauss-Seidel over the springs in the step-by-step
              path's colours and order (cloth/grid.py: each in-plane direction split by the
              parity of a row or column), a whole chunk of lanes at a time: a spring longer than
              (1 + limit) L moves both ends back, split by inverse mass; a lane's last row
              writes its far end into the next lane's first row, one lane on. Then the extras'
              springs, edge by edge. After the sweeps, v += (x - x_before) / h (Provot's
              velocity correction, as the step-by-step path's), column by column where a
              sweep can have moved a particle. Only chunks whose
              springs, as integrated, come within 2 % of the limit are visited (a correction
              can still stretch a spring of a chunk not visited past it: the next substep sees
              it; a pull on the cloth matches the step-by-step path to 1e-9 m in float64,
              tests/test_lanes.py), only their columns' ghosts are copied again, and a substep
              with none skips the colours;
  self-collide  (where the scene declares it, after the limit and the tethers, before the
              contacts, as the step-by-step path) cloth/selfcollision.py's pass: the move
              check against the last rebuild a chunk at a time; where a rebuild is due, every
              position copied out and the lists rebuilt; then only the chunks holding a listed
              particle read into its slot, the listed pairs projected, and the moves and speed
              caps applied back a chunk at a time;
  tears       the same chunks' springs over tear_strain after the limit, and the extras', into
              the tear model's candidates; the frame stops there, the tear model edits the
              topology (Cloth.step), the masks and extras are brought up to date, and the frame
              goes on from the next substep.
Thread order cannot matter: a substep reads one state buffer and writes the other, and the
limit's colours share no particle. A cloth up to PARALLEL_MIN_LANES particles runs a frame as
one serial kernel (a parallel launch costs more than the work); larger ones launch a substep.
"""
import numpy as np
import taichi as ti

from .base import Solver
from ..model import Family
from ..passes import NONE_BAD, SUBSTEP, blown_up, first_bad, runs
from ..physics import (EPS, euler_update, ground_contact, kinematic, push_only,
                       sphere_contact, spring_coefficient, spring_stiffness,
                       strain_correction, tether_bound, xpbd_compliance, xpbd_dlambda)
from ..runtime import Launcher, own_attributes_first, skips_taichi_cse
from ..tearing.base import Change

GHOST = 2          # the stencil reaches two rows (bend springs)
_NO_HAND = (np.zeros(3), np.zeros(3))
X, Y, Z, VX, VY, VZ = range(6)
LIMIT_MARGIN = 0.02    # chunks whose predicted strain comes within this of a threshold are visited


def lane_width(arch, real, n):
    """W = 16 float32 lanes (AVX-512) or 8 float64 on the CPU; None where lanes do not apply:
    on a GPU (its threads are the lanes already) or where a lane would hold under four rows."""
    if arch not in (ti.x64, ti.arm64):
        return None
    w = 8 if real == ti.f64 else 16
    while w > 1 and -(-n // w) < 2 * GHOST:      # ghosts would outnumber a lane's rows
        w //= 2
    return w if w >= 4 else None


class OnLanes(Solver):
    """What a solver with a lane form (Euler, XPBD) shares: its Lanes (None where they do not
    apply: a GPU, box colliders, lanes=False, a grid too small), kept up to date with the
    cloth's topology."""

    @staticmethod
    def make_lanes(physics, g, xpbd=False):
        m = physics.model
        arch = ti.lang.impl.current_cfg().arch
        f = physics.features
        width = (lane_width(arch, m.real, m.n) if m.grid_stencil and not f.boxes
                 and physics.allow_lanes else None)
        return Lanes(physics, m.grid_stencil, width, g, xpbd) if width else None

    def ready(self):
        if self.lanes is not None:
            self.lanes.ready()

    def reset(self):
        """The topology as built again (Cloth.reset)."""
        if self.lanes is not None:
            self.lanes.reset()

    def notify_model_changed(self, change):
        """A tear changed the topology: the lanes' masks and extras follow."""
        if self.lanes is not None and self.lanes.constrained:
            self.lanes.sync(change)

    def lanes_path(self):
        """'lanes xW' ('serial' when a frame is one serial kernel)."""
        return f"lanes x{self.lanes.W}" + (" serial" if self.lanes.serial else "")


@own_attributes_first
@ti.data_oriented
class Lanes:
    def __init__(self, physics, stencil, width, g, xpbd=False):
        self.physics, self.stencil = physics, stencil
        self.xpbd = xpbd                # XPBD's substep (solvers/xpbd.py) instead of Euler's
        self.model, self.state, self.params = physics.model, physics.state, physics.params
        self.hand = physics.hand
        f = self.features = physics.features
        # a frame of a small cloth is one launch: Taichi's per-call Python was most of it
        self.launch_frame, self.launch_substep = Launcher(self, "frame"), Launcher(self, "one_substep")
        m = self.model
        n, W = m.n, width
        # chunk colours agree across lanes when R is a multiple of their period: 2 for the
        # parity of a row, 4 for XPBD's bend colours (the parity of row // 2)
        period = 4 if xpbd and any(abs(o[0]) == 2 for o in stencil) else 2
        R = -(-n // W)
        R += -R % period
        self.n, self.W, self.R = n, W, R
        real = self.real = m.real
        self.serial = m.loops.lanes
        self.provot = f.strain_limit
        self.tearing = f.tearing
        self.tethered = f.tethers      # long-range attachments (cloth/tethers.py)
        self.constrained = f.strain_limit or f.tearing or f.tethers
        self.masked = f.tearing         # springs can be cut: alive masks (else all 1, not read)
        self.P0 = m.particle_count      # grid particles; slots from P0 on are extras
        G2 = 2 * GHOST
        # s[buffer, component, GHOST + ib, GHOST + j]: x, y, z, vx, vy, vz of lane chunks
        self.s = g.vector(W, real, (2, 6, R + G2, n + G2))
        self.w = g.vector(W, real, (R + G2, n + G2))    # inverse mass (ghosted); 0 pinned, held
        self.m = g.vector(W, real, (R, n))
        self.held = g.vector(W, real, (R, n))            # 1 where the hand holds the particle
        self.bad = g.field(ti.i32, ())                    # scatter's blow-up check
        self.pushes = self.serial and not xpbd            # each spring once (step_chunk's push)
        if self.pushes:                                   # the reactions pushed ahead
            self.facc = g.vector(W, real, (3, R, n + G2))
        self.off = g.vector(W, real, (3, R, n))          # its offset from the hand's goal (m)
        if f.wind:
            self.nrm = g.vector(W, real, (3, R, n))      # area normals, taken at the frame's start
        # inside[GHOST + d, ib]: 1 in lane l if row l*R + ib + d lies in the grid, else 0
        rows = np.arange(W)[None, :] * R + np.arange(R)[:, None]
        d = np.arange(-GHOST, GHOST + 1)[:, None, None]
        self.inside = g.vector(W, real, (2 * GHOST + 1, R))
        self._inside = ((rows + d >= 0) & (rows + d < n)).astype(m.np_real)
        self.forward = [k for k, o in enumerate(stencil)
                        if o[2] != Family.BEND and (o[0] > 0 or (o[0] == 0 and o[1] > 0))]
        # Provot's colours in cloth/grid.py's order: (stencil slot, parity axis)
        slot = {(o[0], o[1]): k for k, o in enumerate(stencil) if o[2] != Family.BEND}
        self.limit_order = [(slot[d], ax) for d, ax in (((1, 0), 0), ((0, 1), 1), ((1, 1), 0),
                                                         ((1, -1), 0)) if d in slot]
        # XPBD's colours, the step-by-step path's order (cloth/grid.py): (stencil slot, axis,
        # block: colours alternate every `block` rows or columns); every spring, bend included
        allslot = {(o[0], o[1]): k for k, o in enumerate(stencil)}
        self.solve_order = [(allslot[d], ax, bl) for d, ax, bl in (
            ((1, 0), 0, 1), ((0, 1), 1, 1), ((1, 1), 0, 1), ((1, -1), 0, 1), ((2, 0), 0, 2),
            ((0, 2), 1, 2)) if d in allslot] if xpbd else []
        if xpbd:                        # lambda, carried across a substep's sweeps
            self.lam = g.vector(W, real, (len(self.solve_order), R, n))
        if self.constrained:
            O = len(stencil)
            if self.masked:
                self.alive = g.vector(W, real, (O, R, n))    # 1 while the stencil spring is uncut
                self.whole = g.field(ti.i32, (R, n))         # 1 while every mask of the chunk is 1
            self.flag = g.field(ti.i32, (R, n))          # 1: near a threshold, visit it
            self.n_flag = g.field(ti.i32, ())            # flagged chunks this substep
            self.col_flag = g.field(ti.i32, n)           # 1: column j holds one (or was moved)
            E = max(1, m.capacity - self.P0)
            self.ex_x = g.vector(3, real, (2, E))        # the extras' state
            self.ex_v = g.vector(3, real, (2, E))
            self.ex_f = g.vector(3, real, E)             # their spring forces this substep
            self.ex_springs = g.field(ti.i32, max(1, m.spring_capacity))   # springs off the lanes
            self.n_ex = g.field(ti.i32, ())
            # the in-plane ones among them, which Provot's sweeps visit (fraying's bindings and
            # yarn bend springs are two thirds of its extras)
            self.ex_limited = g.field(ti.i32, max(1, m.spring_capacity))
            self.n_limited = g.field(ti.i32, ())
            self.spring_of = g.field(ti.i32, (max(1, len(self.forward)), self.P0))
            self.found = g.field(ti.i32, ())
            if xpbd:
                self.ex_lam = g.field(real, max(1, m.spring_capacity))
        if self.provot:                 # positions before Provot's sweeps (v += dx / h after)
            self.xs = g.vector(W, real, (3, R, n))
            self.ex_xs = g.vector(3, real, max(1, m.capacity - self.P0))
        if self.tethered:
            self.anc = g.vector(W, real, (3, R, n))       # each particle's pin (where it is)
            self.tlen = g.vector(W, real, (R, n))         # its rest distance; 0: no tether
        # self-collision (cloth/selfcollision.py) on the lanes' state; xb: each chunk's
        # positions at the last rebuild of the neighbour lists (the move check)
        self.selfc = physics.selfc if f.self_collision else None
        self.self_colliding = self.selfc is not None
        if self.self_colliding:
            self.xb = g.vector(W, real, (3, R, n))
            # the self-collision slot of each lane (-1: none listed), the chunks with one, the
            # first extra's slot, for the lists of this epoch (SelfCollision.epoch)
            self.lane_slot = g.vector(W, ti.i32, (R, n))
            self.slot_chunks = g.field(ti.i32, R * n)
            self.n_slot_chunks = g.field(ti.i32, ())
            self.first_extra = g.field(ti.i32, ())
            self.at_epoch = g.field(ti.i32, ())
        self.extra_springs = []         # python mirror of ex_springs
        self.extra_set = set()

    @property
    def skip_taichi_cse(self):
        """The lanes' kernels compile without Taichi's CSE pass (runtime.skips_taichi_cse)
        where the pass costs most and the frames least: a frame with tearing or Provot's limit
        and no self-collision pass. A cold first frame, skipped against kept: the tear scene's
        rip 25.7 against 107.5 s, bench.warp's tearable cloth 20.1 against 61.0 s, Provot's
        14.7 against 37.2 s, at 2 to 4 % of a frame; without either, 6.9 against 12.3 s
        (bench.warp's untearable cloth) at 5 % of a frame; fold's frames 14 % slower
        (docs/performance.md, start-up)."""
        f = self.features
        return not self.self_colliding and (f.tearing or f.strain_limit)

    def ready(self):
        """After the fields exist: lane masks, the spring table, and the masks and extras of
        the topology now (a solver made after a tear, by switching integrators, takes the
        torn cloth over, not the cloth as built)."""
        self.inside.from_numpy(self._inside)
        if self.self_colliding:
            self.at_epoch[None] = -1        # no slot placed yet
        if self.constrained:
            self.reset()
            if not self.model.intact[None]:
                self.sync(Change(springs=set(range(self.model.live_springs[None]))))
        if self.serial and self.tearing:
            # a serial frame gathers and scatters inside its kernel; the scatter a tear's stop
            # launches is compiled now (a state round trip), not in the frame of the first tear
            self.gather(0)
            self.scatter(0)

    def reset(self):
        """The topology as built: every stencil spring alive, no extras; the buffers zero as a
        new cloth's (gather never writes the padding rows, and a blow-up leaves NaN there that
        a masked spring term, 0 * NaN, would carry into the next run)."""
        self.s.fill(0)
        if self.pushes:
            self.facc.fill(0)
        if not self.constrained:
            return
        if self.masked:
            self.alive.fill(1.0)
            self.whole.fill(1)
        self.extra_springs, self.extra_set = [], set()
        self.ex_synced = 0              # extra_springs[:ex_synced] are in ex_springs
        # n_ex = 0 through sync's kernel: compiled now, not in the frame of the first tear
        one = np.zeros(1, np.int32)
        self._sync(one, one, np.zeros(1, self.model.np_real), 0, one - 1, 0, 0, one - 1)
        self._refresh(0, one - 1, one - 1)      # the same for the refresh after an edit (no rows)
        top, n = self.model.top, self.n
        a, b = top.springs[:, 0], top.springs[:, 1]
        self.orig = top.springs.copy()
        d = np.stack([b // n - a // n, b % n - a % n], 1)
        index = {(o[0], o[1]): k for k, o in enumerate(self.stencil)}
        self.slot_a = np.array([index[(int(x), int(y))] for x, y in d], np.int32)
        self.slot_b = np.array([index[(-int(x), -int(y))] for x, y in d], np.int32)
        table = np.full((max(1, len(self.forward)), self.P0), -1, np.int32)
        for r, k in enumerate(self.forward):
            sel = self.slot_a == k
            table[r, a[sel]] = np.nonzero(sel)[0]
            sel = self.slot_b == k
            table[r, b[sel]] = np.nonzero(sel)[0]
        self.spring_of.from_numpy(table)
        if self.tethered:
            self.write_tethers()

    def write_tethers(self):
        """The tethers as built (physics.tethers) to the lanes: pins' positions and lengths."""
        t, n, R, W = self.physics.tethers, self.n, self.R, self.W
        anc, tl = np.zeros((3, R, n, W)), np.zeros((R, n, W))
        i = np.arange(W)[None, :] * R + np.arange(R)[:, None]          # (R, W) grid rows
        ok = i < n
        p = (np.minimum(i, n - 1)[:, None, :] * n + np.arange(n)[None, :, None])  # (R, n, W)
        a = np.maximum(t.anchor[p], 0)
        anc[:] = np.where(ok[:, None, :, None], t.rest[a], 0.0).transpose(3, 0, 1, 2)
        tl[:] = np.where(ok[:, None, :], t.length[p], 0.0)
        self.anc.from_numpy(anc.astype(self.model.np_real))
        self.tlen.from_numpy(tl.astype(self.model.np_real))

    # ---- layout
    @ti.func
    def particle(self, ib, j, l):
        """Grid particle of lane l in chunk (ib, j), or -1 for padding rows past n."""
        i = l * self.R + ib
        p = -1
        if 0 <= i < self.n:
            p = i * self.n + j
        return p

    @ti.func
    def lane_of(self, p):
        """(GHOST + ib, GHOST + j, l) of grid particle p."""
        i, j = p // self.n, p % self.n
        l = i // self.R
        return i - l * self.R + GHOST, j + GHOST, l

    @ti.func
    def get(self, b, p):
        """x, v of particle p (grid or extra) in buffer b."""
        x, v = ti.Vector.zero(self.real, 3), ti.Vector.zero(self.real, 3)
        if p < self.P0:
            gi, gj, l = self.lane_of(p)
            for k in ti.static(range(3)):
                x[k] = self.s[b, k, gi, gj][l]
                v[k] = self.s[b, 3 + k, gi, gj][l]
        else:
            x, v = self.ex_x[b, p - self.P0], self.ex_v[b, p - self.P0]
        return x, v

    @ti.func
    def put(self, b, p, x, v):
        if p < self.P0:
            gi, gj, l = self.lane_of(p)
            for k in ti.static(range(3)):
                self.s[b, k, gi, gj][l] = x[k]
                self.s[b, 3 + k, gi, gj][l] = v[k]
        else:
            self.ex_x[b, p - self.P0], self.ex_v[b, p - self.P0] = x, v

    @ti.kernel
    @skips_taichi_cse
    def gather(self, b: ti.i32):
        """State, masses, the hand and normals -> the lanes (ghosts included) and the extras."""
        self.gather_state(b)

    @ti.func
    def gather_state(self, b):
        m, st, hand = self.model, self.state, self.hand
        ti.loop_config(serialize=self.serial)
        for gr, j in ti.ndrange(self.R + 2 * GHOST, self.n):
            ib = gr - GHOST
            for l in ti.static(range(self.W)):
                # a ghost row belongs to the neighbouring lane: i = l*R + ib covers it
                i = l * self.R + ib
                if 0 <= i < self.n:
                    p = i * self.n + j
                    for k in ti.static(range(3)):
                        self.s[b, k, gr, j + GHOST][l] = st.x[p][k]
                        self.s[b, 3 + k, gr, j + GHOST][l] = st.v[p][k]
                    self.w[gr, j + GHOST][l] = hand.inv_mass(m.w, p)
                    if 0 <= ib < self.R:
                        self.m[ib, j][l] = m.m[p]
                        self.held[ib, j][l] = ti.cast(hand.held[p] != 0, self.real)
                        for k in ti.static(range(3)):
                            self.off[k, ib, j][l] = hand.offset[p][k]
                            if ti.static(self.features.wind):
                                self.nrm[k, ib, j][l] = st.normal[p][k]
                else:
                    self.w[gr, j + GHOST][l] = 0.0
                    if 0 <= ib < self.R:
                        self.m[ib, j][l] = 0.0
                        self.held[ib, j][l] = 0.0
        if ti.static(self.constrained):
            ti.loop_config(serialize=True)
            for p in range(self.P0, m.live_particles[None]):
                self.ex_x[b, p - self.P0], self.ex_v[b, p - self.P0] = st.x[p], st.v[p]

    def refresh(self, b, change):
        """After a tear's edit, what gather(b) would change and only that (a whole gather was
        a third of a tear event at 128 x 128): the masses a split shared among a particle and
        its copies (share_mass re-weighs only those), and the extras' state. Positions and
        velocities of the grid are as scatter(b) left them, and what gather reads of the hand
        (who is held, their offsets) does not change within a frame."""
        parts = sorted({p for pair in change.splits for p in pair if p < self.P0})
        moved = [int(p) for p in (change.moves[0] if len(change.moves) else ()) if p < self.P0]
        self._refresh(b, np.asarray(parts or [-1], np.int32), np.asarray(moved or [-1], np.int32))

    @ti.kernel
    @skips_taichi_cse
    def _refresh(self, b: ti.i32, parts: ti.types.ndarray(), moved: ti.types.ndarray()):
        m, st = self.model, self.state
        ti.loop_config(serialize=True)
        for k in range(parts.shape[0]):
            if parts[k] >= 0:
                self.write_rows(b, parts[k], False)
        ti.loop_config(serialize=True)
        for k in range(moved.shape[0]):     # grid positions the edit set (fraying's offsets)
            if moved[k] >= 0:
                self.write_rows(b, moved[k], True)
        ti.loop_config(serialize=True)
        for p in range(self.P0, m.live_particles[None]):
            self.ex_x[b, p - self.P0], self.ex_v[b, p - self.P0] = st.x[p], st.v[p]

    @ti.func
    def write_rows(self, b, p, position: ti.template()):
        """Grid particle p's mass (or, `position`, its position in buffer b) into every lane
        row that holds it: its own chunk's, and a neighbour lane's ghost."""
        m, R, W, n = self.model, ti.static(self.R), ti.static(self.W), ti.static(self.n)
        i, j = p // n, p % n
        for d in ti.static(range(-1, 2)):
            l = i // R + d
            gr = i - l * R + GHOST
            if 0 <= l < W and 0 <= gr < R + 2 * GHOST:
                if ti.static(position):
                    for c in ti.static(range(3)):
                        self.s[b, c, gr, j + GHOST][l] = self.state.x[p][c]
                else:
                    self.w[gr, j + GHOST][l] = self.hand.inv_mass(m.w, p)
                    if GHOST <= gr < R + GHOST:
                        self.m[gr - GHOST, j][l] = m.m[p]

    @ti.kernel
    @skips_taichi_cse
    def scatter(self, b: ti.i32) -> ti.i32:
        """Lane buffer b and the extras -> the State's x and v. Returns the blow-up check on
        the way (Physics.find_nonfinite's: the smallest index of a particle whose x or v is
        not finite or that moves faster than SPEED_LIMIT, else -1), not a pass of its own."""
        return self.scatter_state(b)

    @ti.func
    def scatter_state(self, b):
        st = self.state
        self.bad[None] = NONE_BAD
        ti.loop_config(serialize=self.serial)
        for ib, j in ti.ndrange(self.R, self.n):
            for l in ti.static(range(self.W)):
                p = self.particle(ib, j, l)
                if p >= 0:
                    x, v = ti.Vector.zero(self.real, 3), ti.Vector.zero(self.real, 3)
                    for k in ti.static(range(3)):
                        x[k] = self.s[b, k, ib + GHOST, j + GHOST][l]
                        v[k] = self.s[b, 3 + k, ib + GHOST, j + GHOST][l]
                    st.x[p], st.v[p] = x, v
                    if blown_up(x, v, self.real):
                        ti.atomic_min(self.bad[None], p)
        if ti.static(self.constrained):
            ti.loop_config(serialize=True)
            for p in range(self.P0, self.model.live_particles[None]):
                x, v = self.ex_x[b, p - self.P0], self.ex_v[b, p - self.P0]
                st.x[p], st.v[p] = x, v
                if blown_up(x, v, self.real):
                    ti.atomic_min(self.bad[None], p)
        return first_bad(self.bad[None])

    # ---- running substeps
    def step_frame(self, substeps, tear, on_tear):
        """A whole frame (Euler.step_frame, XPBD.step_frame). `tear`: a spring may break;
        on_tear(n) applies the tear model to n candidates and returns its Change or None (the
        lanes stop after the substep that found them, scatter, and go on from the next once
        the topology is synced and the masses refreshed). Returns the blow-up check (scatter)."""
        f, prm = self.features, self.params
        wind = bool(f.wind and prm.wind_blows)
        sweeps = prm.scene.strain_iters if f.strain_limit else 0
        iters = prm.scene.xpbd_iters if self.xpbd else 0
        tear = bool(tear and self.tearing)
        hand = self.hand.start_frame()
        if not self.serial:
            self.gather(0)
        s = 0
        while s < substeps:
            found = self.run(s, substeps, hand, wind, sweeps, tear, iters)
            if found < 0:
                if self.serial:         # the frame kernel gathered and scattered
                    return -found - 2 if found <= -2 else -1
                break
            b = (found + 1) % 2          # the state after the substep that found tears
            self.scatter(b)
            change = on_tear(self.physics.tears.n_cand[None])    # notifies: the lanes sync
            if change is not None:
                self.refresh(b, change)
            s = found + 1
        return self.scatter(substeps % 2)

    def run(self, start, substeps, hand, wind, sweeps, tear, iters=0):
        """Substeps start .. substeps-1 from buffer start % 2; returns the substep after which
        tear candidates wait (its state in buffer (s + 1) % 2), or a negative number at the
        frame's end: -1 (parallel substeps), or the serial frame's scatter check encoded as
        -2 - bad (so -1: nothing bad)."""
        a, b = (np.asarray(e, np.float64) for e in hand) if hand is not None else _NO_HAND
        moving = int(hand is not None)
        if self.serial:
            return self.launch_frame(start, substeps, a, b, moving, wind, sweeps, tear, iters > 1, iters)
        for s in range(start, substeps):
            if self.launch_substep(s, substeps, a, b, moving, wind, sweeps, tear, iters):
                return s
        return -1

    @ti.kernel
    @skips_taichi_cse
    def frame(self, start: ti.i32, substeps: ti.i32, a: ti.types.vector(3, ti.f64),
              b: ti.types.vector(3, ti.f64), moving: ti.i32, wind: ti.template(),
              sweeps: ti.template(), tear: ti.template(), keep: ti.template(),
              iters: ti.i32) -> ti.i32:
        """Substeps of a frame in one serial kernel, for cloths so small that a parallel launch
        a substep would cost more than the work (the State gathered into the lanes first, at
        the frame's start, and scattered back at its end: one launch a frame); stops after a
        substep that found tears (returns it; the caller scatters). XPBD's sweep count is a
        run-time loop here (the panel's slider compiles nothing; keep: more than one, lambda
        carried across them)."""
        if start == 0:
            self.gather_state(0)
        s, found = start, -1
        while s < substeps and found < 0:
            self.substep(s, substeps, a, b, moving, wind, sweeps, tear, iters, keep, False)
            if ti.static(tear):
                if self.found[None] > 0:
                    found = s
            s += 1
        r = found
        if found < 0:
            r = -2 - self.scatter_state(substeps % 2)
        return r

    @ti.kernel
    @skips_taichi_cse
    def one_substep(self, s: ti.i32, substeps: ti.i32, a: ti.types.vector(3, ti.f64),
                    b: ti.types.vector(3, ti.f64), moving: ti.i32, wind: ti.template(),
                    sweeps: ti.template(), tear: ti.template(), iters: ti.template()) -> ti.i32:
        """One substep with parallel loops over the chunks (large cloths); 1 if tears wait."""
        self.substep(s, substeps, a, b, moving, wind, sweeps, tear, iters, iters > 1, True)
        r = 0
        if ti.static(tear):
            r = ti.cast(self.found[None] > 0, ti.i32)
        return r

    @ti.func
    def substep(self, s, substeps, a, b, moving, wind: ti.template(), sweeps: ti.template(),
                tear: ti.template(), iters: ti.template(), keep: ti.template(),
                par: ti.template()):
        """The passes of one substep (module docstring), reading buffer s % 2; iters > 0:
        XPBD's (the prediction, then `iters` sweeps of its constraints)."""
        src = s % 2
        dst = 1 - src
        frac = ti.cast(s + 1, ti.f64) / ti.cast(substeps, ti.f64)   # as Hand.at_substep, in float64
        target = ti.cast(a + (b - a) * frac, self.real)
        # flag chunks near a threshold only where a pass reads the flags (a cloth that can
        # tear, with tear_strain 0 and no Provot limit, as the app compiles drape, does not)
        watch = ti.static(self.constrained and (sweeps > 0 or tear))
        # after Provot's limit or XPBD's constraints, contacts come last (cloth/passes.py's
        # order), else with the integration
        selfc = ti.static(self.self_colliding)
        late = ti.static((sweeps > 0 or self.xpbd or self.tethered or selfc)
                         and (self.features.ground or self.features.spheres))
        if ti.static(watch):
            self.n_flag[None] = 0
            ti.loop_config(serialize=True)
            for j in range(self.n):
                self.col_flag[j] = 0
        if ti.static(par):
            ti.loop_config(serialize=False)
        push = ti.static(self.pushes and not par)      # the serial frame: each spring once
        for ib, j in ti.ndrange(self.R, self.n):
            # two straight-line bodies: a chunk no tear has touched reads no masks
            if ti.static(self.masked):
                if self.whole[ib, j]:
                    self.step_chunk(src, ib, j, target, moving, wind, not late, False, push)
                else:
                    self.step_chunk(src, ib, j, target, moving, wind, not late, True, push)
            else:
                self.step_chunk(src, ib, j, target, moving, wind, not late, False, push)
        if ti.static(self.constrained):
            self.extras_step(src, target, moving, wind, not late)
        self.exchange(dst, 0, 6, par, False, True)
        if ti.static(self.xpbd):
            self.xpbd_sweeps(dst, iters, keep, par)
        if ti.static(watch):
            lim = self.flag_threshold()
            if ti.static(par):
                ti.loop_config(serialize=False)
            for ib, j in ti.ndrange(self.R, self.n):
                self.flag_chunk(dst, ib, j, lim)
        # the passes after the integration in cloth/passes.py's order (SUBSTEP, runs)
        for name in ti.static(SUBSTEP[1:]):
            if ti.static(name == "collide"):    # last, or (not late) inside the integration;
                if ti.static(late):             # then the ghosts of what the passes moved
                    self.collide_pass(dst, par)
                    self.exchange(dst, 0, 6, par, False, True)
                elif ti.static(sweeps > 0 or self.tethered or selfc):   # a tether or a contact
                    self.exchange(dst, 0, 6, par, ti.static(not (self.tethered or selfc)), True)
            elif ti.static(not runs(name, self.features, sweeps, tear)):
                pass
            elif ti.static(name == "limit_strain"):
                self.save_extras(dst)
                if ti.static(par):          # each pass a parallel loop of its own: unrolled
                    for _ in ti.static(range(sweeps)):
                        self.limit_sweep(dst, par)
                else:                       # inside the frame's serial loop: a loop, compiled once
                    for _ in range(sweeps):
                        self.limit_sweep(dst, par)
            elif ti.static(name == "correct_velocities"):
                self.limit_velocities(dst, par)
            elif ti.static(name == "tethers"):
                if ti.static(par):
                    ti.loop_config(serialize=False)
                for ib, j in ti.ndrange(self.R, self.n):
                    self.tether_chunk(dst, ib, j)
            elif ti.static(name == "self_collide"):
                self.self_collide(dst, par)
            else:
                self.find_tears(dst)

    @ti.func
    def tether_chunk(self, b, ib, j):
        """Long-range attachments of chunk (ib, j) (Physics.tether_pass, the same arithmetic):
        a free particle farther from its pin than its rest distance goes back onto that
        sphere and loses the outward part of its velocity."""
        gi, gj = ib + GHOST, j + GHOST
        L = self.tlen[ib, j]
        dx = [self.s[b, e, gi, gj] - self.anc[e, ib, j] for e in ti.static(range(3))]
        l2 = dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2]
        vd = (self.s[b, 3, gi, gj] * dx[0] + self.s[b, 4, gi, gj] * dx[1]
              + self.s[b, 5, gi, gj] * dx[2])
        f, g = tether_bound(l2, vd, L, (L > 0) & (self.w[gi, gj] > 0))
        for e in ti.static(range(3)):
            self.s[b, e, gi, gj] += f * dx[e]
            self.s[b, 3 + e, gi, gj] -= g * dx[e]

    @ti.func
    def self_collide(self, b, par: ti.template()):
        """Self-collision on lane buffer b (SelfCollision.pass_, the same steps and arithmetic):
        the move check against the positions of the last rebuild, a whole chunk at a time;
        where a rebuild is due, every position into the State and the lists rebuilt from
        there; then only the listed particles (the lists are symmetric: every neighbour listed
        is listed itself) are read out of the lanes into their slots, projected, and written
        back with their speed caps (their ghost copies: the exchange after)."""
        sc, m = self.selfc, self.model
        x = ti.static(self.state.x)
        sc.start_moves()
        if ti.static(par):
            ti.loop_config(serialize=False)
        for ib, j in ti.ndrange(self.R, self.n):
            gi, gj = ib + GHOST, j + GHOST
            d2 = ti.Vector([0.0] * self.W, self.real)
            for e in ti.static(range(3)):
                d = self.s[b, e, gi, gj] - self.xb[e, ib, j]
                d2 += d * d
            if any_lane(sc.past_slack(d2)):
                sc.note_moved()
        if ti.static(self.constrained):
            ti.loop_config(serialize=True)
            for p in range(self.P0, m.live_particles[None]):
                if sc.past_slack((self.ex_x[b, p - self.P0] - sc.built_at(p)).norm_sqr()):
                    sc.note_moved()
        sc.plan()
        if ti.static(par):
            ti.loop_config(serialize=False)
        for ib, j in ti.ndrange(ti.select(sc.building() > 0, self.R, 0), self.n):
            gi, gj = ib + GHOST, j + GHOST
            for e in ti.static(range(3)):
                self.xb[e, ib, j] = self.s[b, e, gi, gj]
            for l in ti.static(range(self.W)):
                i = l * self.R + ib
                if i < self.n:
                    for e in ti.static(range(3)):
                        x[i * self.n + j][e] = self.s[b, e, gi, gj][l]
        if ti.static(self.constrained):
            ti.loop_config(serialize=True)
            for p in range(self.P0, sc.building()):
                x[p] = self.ex_x[b, p - self.P0]
        sc.rebuild()
        # which slot each lane holds, for lists new to these lanes (rebuilt just now, or by
        # another solver before a switch of integrator): a vector of slots a chunk (-1: none),
        # the chunks with one, and the extras' slots (the last: slots go by index)
        fresh = sc.lists_epoch() != self.at_epoch[None]
        if ti.static(par):
            ti.loop_config(serialize=False)
        for ib, j in ti.ndrange(ti.select(fresh, self.R, 0), self.n):
            sl = ti.Vector([-1] * self.W, ti.i32)
            for l in ti.static(range(self.W)):
                p = self.particle(ib, j, l)
                if p >= 0:
                    sl[l] = sc.slot_of(p)
            self.lane_slot[ib, j] = sl
        ti.loop_config(serialize=True)
        for _ in range(1):
            if fresh:
                k = 0
                for c in range(self.R * self.n):
                    if any_lane(self.lane_slot[c // self.n, c % self.n] >= 0):
                        self.slot_chunks[k] = c
                        k += 1
                self.n_slot_chunks[None] = k
                f = sc.listed()
                while f > 0:                # (`and` would read act[-1])
                    if sc.particle_in(f - 1) < self.P0:
                        break
                    f -= 1
                self.first_extra[None] = f
                self.at_epoch[None] = sc.lists_epoch()
        if ti.static(par):
            ti.loop_config(serialize=False)
        for k in range(self.n_slot_chunks[None]):     # the listed positions, out of the lanes
            ib, j = self.slot_chunks[k] // self.n, self.slot_chunks[k] % self.n
            sl = self.lane_slot[ib, j]
            for l in ti.static(range(self.W)):
                if sl[l] >= 0:
                    sc.load(sl[l], ti.Vector([self.s[b, e, ib + GHOST, j + GHOST][l]
                                              for e in ti.static(range(3))], self.real))
        if ti.static(self.constrained):
            if ti.static(par):
                ti.loop_config(serialize=False)
            for a in range(self.first_extra[None], sc.listed()):
                sc.load(a, self.ex_x[b, sc.particle_in(a) - self.P0])
        sc.project(ti.static(not par or self.model.loops.heavy))
        h = self.params.dt[None]
        if ti.static(par):
            ti.loop_config(serialize=False)
        for k in range(self.n_slot_chunks[None]):
            # the moves and speed caps of the chunk's listed free particles (the others: 0)
            ib, j = self.slot_chunks[k] // self.n, self.slot_chunks[k] % self.n
            gi, gj = ib + GHOST, j + GHOST
            sl = self.lane_slot[ib, j]
            on = ti.Vector([0.0] * self.W, self.real)
            dx = [ti.Vector([0.0] * self.W, self.real) for _ in ti.static(range(3))]
            for l in ti.static(range(self.W)):
                if sl[l] >= 0:
                    if sc.moves(sl[l]):
                        on[l] = 1.0
                        d = sc.move_of(sl[l])
                        for e in ti.static(range(3)):
                            dx[e][l] = d[e]
            v = [self.s[b, 3 + e, gi, gj] + dx[e] / h for e in ti.static(range(3))]
            sp = ti.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            cap = ti.select(on > 0, sc.cap(sp, h), 1.0)
            for e in ti.static(range(3)):
                self.s[b, e, gi, gj] += dx[e]
                self.s[b, 3 + e, gi, gj] = ti.select(on > 0, v[e] * cap, self.s[b, 3 + e, gi, gj])
        if ti.static(self.constrained):
            ti.loop_config(serialize=True)
            for a in range(self.first_extra[None], sc.listed()):
                if sc.moves(a):
                    k = sc.particle_in(a) - self.P0
                    self.ex_x[b, k], self.ex_v[b, k] = sc.moved_by(a, self.ex_x[b, k],
                                                                   self.ex_v[b, k], h)

    @ti.func
    def limit_sweep(self, dst, par: ti.template()):
        """One Gauss-Seidel sweep of Provot's limit in the step-by-step path's order
        (cloth/grid.py): each in-plane direction's two parity colours, then the extras."""
        if ti.static(par):              # a parallel loop a colour: unrolled
            for k, axis in ti.static(self.limit_order):
                for c in ti.static(range(2)):
                    self.limit_colour(dst, k, axis, c, par)
        elif self.n_flag[None] > 0:     # serial: a loop, the colour's body compiled once;
            for k, axis in ti.static(self.limit_order):    # nothing flagged, nothing to do
                for c in range(2):
                    self.limit_colour(dst, k, axis, c, par)
        self.limit_extras(dst)          # (grid ends it moves: in the next exchange's columns)

    @ti.func
    def save_extras(self, b):
        """The extras' positions before Provot's sweeps (the grid's: flag_chunk)."""
        ti.loop_config(serialize=True)
        for i in range(self.model.live_particles[None] - self.P0):
            self.ex_xs[i] = self.ex_x[b, i]

    @ti.func
    def limit_velocities(self, b, par: ti.template()):
        """Provot's velocity correction after the sweeps, v += (x - x_before) / h (as the
        step-by-step path's correct_velocities), in the columns a sweep can have moved (a
        flagged chunk's and its neighbours') and the extras; elsewhere x - x_before is 0."""
        n = ti.static(self.n)
        h = self.params.dt[None]
        if ti.static(par):
            ti.loop_config(serialize=False)
        for j in range(n):
            if self.near_flagged(j):
                gj = j + GHOST
                for ib in range(self.R):
                    gi = ib + GHOST
                    for e in ti.static(range(3)):
                        self.s[b, 3 + e, gi, gj] += (self.s[b, e, gi, gj] - self.xs[e, ib, j]) / h
        ti.loop_config(serialize=True)
        for i in range(self.model.live_particles[None] - self.P0):
            self.ex_v[b, i] += (self.ex_x[b, i] - self.ex_xs[i]) / h

    @ti.func
    def near_flagged(self, j):
        """Column j or a neighbour holds a flagged chunk (or a moved end): what a constraint
        pass can have moved."""
        n = ti.static(self.n)
        return (self.col_flag[j] + self.col_flag[ti.max(j - 1, 0)]
                + self.col_flag[ti.min(j + 1, n - 1)]) > 0

    @ti.func
    def exchange(self, b, k0: ti.template(), k1: ti.template(), par: ti.template(),
                 near: ti.template(), below: ti.template()):
        """Each lane's copy of its neighbours' edge rows, shifted by one lane: below lane l's
        first row sit lane l-1's last rows, above its last row lane l+1's first. near: only
        the columns a constraint pass can have moved (a flagged chunk's and its neighbours').
        below=False: the rows above only (all a colour pass reads: its springs point up)."""
        R = ti.static(self.R)
        ti.loop_config(serialize=True)
        for k, e, j in ti.ndrange((k0, k1), GHOST, self.n):
            go = True
            if ti.static(near):
                go = self.near_flagged(j)
            if go:
                gj = j + GHOST
                if ti.static(below):
                    self.s[b, k, e, gj] = shift(self.s[b, k, R + e, gj], 1)
                self.s[b, k, R + GHOST + e, gj] = shift(self.s[b, k, GHOST + e, gj], -1)

    @ti.func
    def up(self, b, c0: ti.template(), ib, gj, k: ti.template(), cross: ti.template()):
        """Components c0 .. c0 + 2 of chunk (ib, j) minus those of stencil spring k's far end,
        lane by lane, as a colour pass reads them. cross: the far end lies past the lane's last
        row, in the next lane's row ib + di - R, and is read there (one lane on) instead of from
        the ghost rows, which so need no refresh before each colour (once exchanged they hold
        the same values)."""
        di, dj = ti.static(self.stencil[k][0], self.stencil[k][1])
        gi, jq = ib + GHOST, gj + dj
        q = gi + di - ti.static(self.R if cross else 0)
        by = ti.static(-1 if cross else 0)
        return (self.s[b, c0, gi, gj] - shift(self.s[b, c0, q, jq], by),
                self.s[b, c0 + 1, gi, gj] - shift(self.s[b, c0 + 1, q, jq], by),
                self.s[b, c0 + 2, gi, gj] - shift(self.s[b, c0 + 2, q, jq], by))

    @ti.func
    def alive_of(self, k: ti.template(), ib, j):
        """Stencil spring k's masks in chunk (ib, j): 1 where it is uncut (all 1 where nothing
        can cut it)."""
        r = ti.Vector([1.0] * self.W, self.real)
        if ti.static(self.masked):
            r = self.alive[k, ib, j]
        return r

    @ti.func
    def crosses(self, ib, k: ti.template()):
        """Stencil spring k of chunk row ib has its far end in the next lane."""
        r = False
        if ti.static(self.stencil[k][0] > 0):
            r = ib + self.stencil[k][0] >= self.R
        return r

    # ---- integrate
    @ti.func
    def step_chunk(self, src, ib, j, target, moving, wind: ti.template(), contacts: ti.template(),
                   masked: ti.template(), push: ti.template()):
        """Chunk (ib, j) through the integration: gravity, drag and wind (seed eq. 3), the
        grid's springs with dampers (seed eq. 4), symplectic or explicit Euler (eq. 7), the
        hand, collision projection (Mueller et al. 2007): Euler.advance's physics, lane by
        lane. push (a serial loop, chunks in row-major order): each spring is worked out once,
        at the end a forward stencil slot starts from, which adds its reaction into the far
        end's accumulator (Newton's third law; the far chunk comes later in the loop), except
        a spring that crosses into the next lane, whose far chunk came first: both ends work
        that one out, as without push every spring."""
        prm = self.params
        dst = 1 - src
        h = prm.dt[None]
        explicit = prm.explicit[None] == 1
        kd = prm.kd[None]
        mu = prm.friction[None]
        gi, gj = ib + GHOST, j + GHOST
        x0, x1, x2 = self.s[src, X, gi, gj], self.s[src, Y, gi, gj], self.s[src, Z, gi, gj]
        v0, v1, v2 = self.s[src, VX, gi, gj], self.s[src, VY, gi, gj], self.s[src, VZ, gi, gj]
        m, w = self.m[ib, j], self.w[gi, gj]
        nx, ny, nz = ti.zero(x0), ti.zero(x0), ti.zero(x0)
        if ti.static(wind):
            nx, ny, nz = self.nrm[0, ib, j], self.nrm[1, ib, j], self.nrm[2, ib, j]
        f0, f1, f2 = ti.zero(x0), ti.zero(x0), ti.zero(x0)
        if ti.static(push):             # and the reactions earlier chunks pushed here
            f0, f1, f2 = self.physics.add_external([self.facc[e, ib, gj] for e in range(3)],
                                                   m, v0, v1, v2, nx, ny, nz, wind)
            for e in ti.static(range(3)):
                self.facc[e, ib, gj] = ti.zero(x0)
        else:
            f0, f1, f2 = self.physics.add_external(None, m, v0, v1, v2, nx, ny, nz, wind)
        # the springs as forces; XPBD predicts with the external forces alone
        for k, o in ti.static(enumerate(self.stencil if not self.xpbd else [])):
            di, dj = ti.static(o[0], o[1])
            if ti.static(not push or di > 0 or (di == 0 and dj > 0)):
                d = self.spring_term(src, k, ib, j, x0, x1, x2, v0, v1, v2, kd, masked)
                f0 += d[0]
                f1 += d[1]
                f2 += d[2]
                if ti.static(push):     # the reaction, unless the far end is in the next lane
                    if ti.static(di == 0):
                        for e in ti.static(range(3)):
                            self.facc[e, ib, gj + dj] -= d[e]
                    elif ib + di < self.R:
                        for e in ti.static(range(3)):
                            self.facc[e, ib + di, gj + dj] -= d[e]
            elif ib + di < 0:           # push, a backward slot from the previous lane: here
                d = self.spring_term(src, k, ib, j, x0, x1, x2, v0, v1, v2, kd, masked)
                f0 += d[0]
                f1 += d[1]
                f2 += d[2]
        # w = 0 (pinned, held, padding) holds a lane still
        y0, n0 = euler_update(x0, v0, f0, w, h, explicit)
        y1, n1 = euler_update(x1, v1, f1, w, h, explicit)
        y2, n2 = euler_update(x2, v2, f2, w, h, explicit)
        if moving:
            hm = self.held[ib, j] > 0
            g0, u0 = kinematic(target[0] + self.off[0, ib, j], x0, h)
            g1, u1 = kinematic(target[1] + self.off[1, ib, j], x1, h)
            g2, u2 = kinematic(target[2] + self.off[2, ib, j], x2, h)
            y0, y1, y2 = ti.select(hm, g0, y0), ti.select(hm, g1, y1), ti.select(hm, g2, y2)
            n0, n1, n2 = ti.select(hm, u0, n0), ti.select(hm, u1, n1), ti.select(hm, u2, n2)
        if ti.static(contacts and (self.features.ground or self.features.spheres)):
            y0, y1, y2, n0, n1, n2 = self.collide_lanes(y0, y1, y2, n0, n1, n2, w > 0, mu)
        out = ti.static([(X, y0), (Y, y1), (Z, y2), (VX, n0), (VY, n1), (VZ, n2)])
        for k in ti.static(range(6)):
            self.s[dst, k, gi, gj] = out[k][1]

    @ti.func
    def spring_term(self, src, k: ti.template(), ib, j, x0, x1, x2, v0, v1, v2, kd,
                    masked: ti.template()):
        """Stencil spring k's force on chunk (ib, j)'s particles (seed eq. 4), lane by lane:
        (a dx, a dy, a dz) with a from spring_coefficient, 0 where the spring does not exist
        (ghost columns, rows past the grid, cut)."""
        n = ti.static(self.n)
        prm = self.params
        di, dj, fam = ti.static(self.stencil[k][0], self.stencil[k][1], self.stencil[k][2])
        L = self.real(self.stencil[k][3])
        gi, gj = ib + GHOST, j + GHOST
        q, jq = gi + di, gj + dj
        kk = spring_stiffness(prm.k_family[None][fam], fam, L, self.features.membrane)
        dx = x0 - self.s[src, X, q, jq]
        dy = x1 - self.s[src, Y, q, jq]
        dz = x2 - self.s[src, Z, q, jq]
        du = v0 - self.s[src, VX, q, jq]
        dv = v1 - self.s[src, VY, q, jq]
        dw = v2 - self.s[src, VZ, q, jq]
        a = spring_coefficient(dx, dy, dz, du, dv, dw, kk, kd, L,
                               push_only(fam, self.features.membrane))
        # columns outside the grid are ghosts (zeros): a scalar mask, no branch
        mask = self.inside[di + GHOST, ib] * ti.select(0 <= j + dj < n, 1.0, 0.0)
        if ti.static(masked):
            mask *= self.alive[k, ib, j]
        a *= mask
        return a * dx, a * dy, a * dz

    @ti.func
    def flag_threshold(self):
        """(1 + the smallest strain that matters - LIMIT_MARGIN)^2: Provot's limit or the tear
        threshold, whichever is lower."""
        prm = self.params
        lim = ti.cast(1e9, self.real)
        if ti.static(self.provot):
            lim = prm.strain_limit[None]
        if prm.tear_strain[None] > 0:
            lim = ti.min(lim, prm.tear_strain[None])
        return (1.0 + lim - LIMIT_MARGIN) ** 2

    @ti.func
    def flag_chunk(self, b, ib, j, lim):
        """Flag chunk (ib, j) if one of its in-plane springs, as integrated, is within
        LIMIT_MARGIN of a threshold: only those chunks are visited by Provot's sweeps and the
        tear search (padding lanes, rows past n, have no springs to watch)."""
        n = ti.static(self.n)
        gi, gj = ib + GHOST, j + GHOST
        x0, x1, x2 = self.s[b, X, gi, gj], self.s[b, Y, gi, gj], self.s[b, Z, gi, gj]
        if ti.static(self.provot):
            self.xs[X, ib, j], self.xs[Y, ib, j], self.xs[Z, ib, j] = x0, x1, x2
        near = ti.Vector([0] * self.W, ti.i32)
        for k, o in ti.static(enumerate(self.stencil)):
            di, dj, fam = ti.static(o[0], o[1], o[2])
            if ti.static(fam != Family.BEND):
                L = self.real(o[3])
                q, jq = gi + di, gj + dj
                dx = x0 - self.s[b, X, q, jq]
                dy = x1 - self.s[b, Y, q, jq]
                dz = x2 - self.s[b, Z, q, jq]
                mask = (self.inside[di + GHOST, ib] * self.inside[GHOST, ib]
                        * ti.select(0 <= j + dj < n, 1.0, 0.0) * self.alive_of(k, ib, j))
                near |= (mask > 0) & (dx * dx + dy * dy + dz * dz > lim * L * L)
        if any_lane(near):
            self.flag[ib, j] = 1
            ti.atomic_add(self.n_flag[None], 1)
            self.col_flag[j] = 1
        else:
            self.flag[ib, j] = 0

    @ti.func
    def collide_pass(self, b, par: ti.template()):
        """Ground and sphere contacts after Provot's limit (as Physics.collide_pass): every
        chunk, then the extras."""
        mu = self.params.friction[None]
        if ti.static(par):
            ti.loop_config(serialize=False)
        for ib, j in ti.ndrange(self.R, self.n):
            gi, gj = ib + GHOST, j + GHOST
            y0, y1, y2, n0, n1, n2 = self.collide_lanes(
                self.s[b, X, gi, gj], self.s[b, Y, gi, gj], self.s[b, Z, gi, gj],
                self.s[b, VX, gi, gj], self.s[b, VY, gi, gj], self.s[b, VZ, gi, gj],
                self.w[gi, gj] > 0, mu)
            out = ti.static([(X, y0), (Y, y1), (Z, y2), (VX, n0), (VY, n1), (VZ, n2)])
            for k in ti.static(range(6)):
                self.s[b, out[k][0], gi, gj] = out[k][1]
        if ti.static(self.constrained):
            ti.loop_config(serialize=True)
            for p in range(self.P0, self.model.live_particles[None]):
                if self.hand.moves_freely(self.model.w, p):
                    xo, vo = self.physics.collide_particle(self.ex_x[b, p - self.P0],
                                                           self.ex_v[b, p - self.P0], mu)
                    self.ex_x[b, p - self.P0], self.ex_v[b, p - self.P0] = xo, vo

    @ti.func
    def collide_lanes(self, x0, x1, x2, v0, v1, v2, moving, mu):
        """Ground and sphere projection with friction (Physics.collide_particle's), lane by lane."""
        md = self.model
        if ti.static(self.features.ground):
            x1, v0, v1, v2 = ground_contact(x1, v0, v1, v2, moving, md.ground_y[None], mu)
        for i in ti.static(range(self.features.spheres)):
            x0, x1, x2, v0, v1, v2 = sphere_contact(x0, x1, x2, v0, v1, v2, moving,
                                                    md.sphere_c[i], md.sphere_r[i], mu)
        return x0, x1, x2, v0, v1, v2

    # ---- the extras: springs off the lanes, particles made by splits
    @ti.func
    def extras_step(self, src, target, moving, wind: ti.template(), contacts: ti.template()):
        """The springs the lanes do not hold (re-pointed or duplicated by a split) add their
        force to both ends: a grid end takes the impulse the Euler update would give it
        (h w F to v, and h^2 w F to x unless explicit), then is projected out of colliders
        again; the extras integrate as the lanes do (Euler, hand, contacts). Under XPBD only
        the prediction: its sweeps (xpbd_extras) handle these springs."""
        md, prm, hand, st = self.model, self.params, self.hand, self.state
        dst = 1 - src
        h = prm.dt[None]
        explicit = prm.explicit[None] == 1
        mu = prm.friction[None]
        ti.loop_config(serialize=True)
        for k in range(md.live_particles[None] - self.P0):
            self.ex_f[k] = ti.zero(self.ex_f[k])
        if ti.static(not self.xpbd):       # XPBD: the constraint sweeps move them
            ti.loop_config(serialize=True)
            for e in range(self.n_ex[None]):
                s = self.ex_springs[e]
                if md.spring_alive[s]:
                    pa, pb = md.spring_a[s], md.spring_b[s]
                    xa, va = self.get(src, pa)
                    xb, vb = self.get(src, pb)
                    L = md.spring_L[s]
                    kk, kds = self.physics.spring_k_kd(s)
                    d, dv = xa - xb, va - vb
                    c = spring_coefficient(d[0], d[1], d[2], dv[0], dv[1], dv[2], kk, kds, L,
                                           push_only(md.spring_family[s], self.features.membrane))
                    for end in ti.static(range(2)):
                        p = pa if end == 0 else pb
                        fp = c * d if end == 0 else -c * d
                        if p < self.P0:
                            w = hand.inv_mass(md.w, p)
                            if w > 0:
                                xn, vn = self.get(dst, p)
                                vn += h * w * fp
                                if not explicit:
                                    xn += h * h * w * fp
                                if ti.static(contacts):
                                    xn, vn = self.physics.collide_particle(xn, vn, mu)
                                self.put(dst, p, xn, vn)
                        else:
                            self.ex_f[p - self.P0] += fp
        ti.loop_config(serialize=True)
        for p in range(self.P0, md.live_particles[None]):
            xp, vp = self.ex_x[src, p - self.P0], self.ex_v[src, p - self.P0]
            xo, vo = xp, vp
            if hand.moves_freely(md.w, p):
                fs, nn = self.ex_f[p - self.P0], ti.zero(vp)
                if ti.static(wind):
                    nn = st.normal[p]
                f0, f1, f2 = self.physics.add_external([fs[0], fs[1], fs[2]], md.m[p], vp[0], vp[1],
                                                       vp[2], nn[0], nn[1], nn[2], wind)
                fp = ti.Vector([f0, f1, f2], self.real)
                xo, vo = euler_update(xp, vp, fp, md.w[p], h, explicit)
                if ti.static(contacts):
                    xo, vo = self.physics.collide_particle(xo, vo, mu)
            elif hand.held[p] and moving:
                xo, vo = kinematic(target + hand.offset[p], xp, h)
            self.ex_x[dst, p - self.P0], self.ex_v[dst, p - self.P0] = xo, vo

    # ---- a colour's chunks and a spring's two ends
    @ti.func
    def across(self, b, c0: ti.template(), gi, gj, q, jq):
        """Components c0 .. c0 + 2 (x or v) of chunk (gi, gj) minus those of (q, jq): a
        stencil spring's x12 or v12, lane by lane."""
        return (self.s[b, c0, gi, gj] - self.s[b, c0, q, jq],
                self.s[b, c0 + 1, gi, gj] - self.s[b, c0 + 1, q, jq],
                self.s[b, c0 + 2, gi, gj] - self.s[b, c0 + 2, q, jq])

    def colour_span(self, axis, block):
        """The loop over a colour's chunks: half the rows (axis 0) or half the columns."""
        if axis == 0:
            return self.R // 2, self.n
        return self.R, block * (-(-self.n // (2 * block)))

    @ti.func
    def colour_chunk(self, a, bb, c, axis: ti.template(), block: ti.template()):
        """Chunk (ib, j) of colour c at loop index (a, bb): rows (or columns) in blocks of
        `block`, colour c holding blocks c, c + 2, ... (j may pass n: the caller skips it)."""
        ib, j = 2 * block * (a // block) + block * c + a % block, bb
        if ti.static(axis == 1):
            ib, j = a, 2 * block * (bb // block) + block * c + bb % block
        return ib, j

    @ti.func
    def move_ends(self, b, k: ti.template(), ib, j, cf, dx, dy, dz, wp, wq, h,
                  cross: ti.template(), vel: ti.template()):
        """Stencil spring k of chunk (ib, j) moves its ends by wp cf x12 and -wq cf x12, and
        where vel their velocities too (v += dx / h); cross: the far end is in the next lane
        (a lane's last rows), written there, one lane on, into its first rows."""
        R = ti.static(self.R)
        di, dj = ti.static(self.stencil[k][0], self.stencil[k][1])
        gi, gj = ib + GHOST, j + GHOST
        q, jq = gi + di, gj + dj
        d = ti.static([dx, dy, dz])
        for e in ti.static(range(3)):
            mp = wp * cf * d[e]
            self.s[b, e, gi, gj] += mp
            if ti.static(vel):
                self.s[b, 3 + e, gi, gj] += mp / h
        if ti.static(cross):
            for e in ti.static(range(3)):
                mv = shift(-wq * cf * d[e], 1)
                self.s[b, e, gi + di - R, jq] += mv
                if ti.static(vel):
                    self.s[b, 3 + e, gi + di - R, jq] += mv / h
        else:
            for e in ti.static(range(3)):
                mv = -wq * cf * d[e]
                self.s[b, e, q, jq] += mv
                if ti.static(vel):
                    self.s[b, 3 + e, q, jq] += mv / h

    # ---- XPBD's constraints (solvers/xpbd.py)
    @ti.func
    def xpbd_sweeps(self, b, iters: ti.template(), keep: ti.template(), par: ti.template()):
        """`iters` Gauss-Seidel sweeps of XPBD's distance constraints over every stencil
        spring in the step-by-step path's colours and order, then the extras' springs;
        lambda starts from 0 each substep (Macklin et al. 2019's small steps: iters = 1) and
        is kept across sweeps where keep (iters > 1). iters: a Python int where the sweeps are
        parallel loops (unrolled), a run-time value in the serial frame kernel."""
        if ti.static(keep):
            for r, ib, j in ti.ndrange(ti.static(len(self.solve_order)), self.R, self.n):
                self.lam[r, ib, j] = ti.zero(self.lam[r, ib, j])
            if ti.static(self.constrained):
                ti.loop_config(serialize=True)
                for e in range(self.n_ex[None]):
                    self.ex_lam[self.ex_springs[e]] = 0.0
        # each colour reads its far ends where they are now (Lanes.up), positions and
        # velocities (the dampers read the far end's velocity)
        if ti.static(par):              # a parallel loop a colour: unrolled
            for _ in ti.static(range(iters)):
                for r in ti.static(range(len(self.solve_order))):
                    for c in ti.static(range(2)):
                        self.xpbd_colour(b, r, c, keep, par)
                self.xpbd_extras(b, keep)
        else:                           # serial: loops, each colour's body compiled once
            for _ in range(iters):
                for r in ti.static(range(len(self.solve_order))):
                    for c in range(2):
                        self.xpbd_colour(b, r, c, keep, par)
                self.xpbd_extras(b, keep)
        self.exchange(b, 0, 6, par, False, True)      # every ghost, for the passes after

    @ti.func
    def xpbd_colour(self, b, r: ti.template(), c, keep: ti.template(), par: ti.template()):
        """Colour c of solve_order[r]: XPBD's update (Macklin et al. 2016, eq. 18, with the
        damping of eq. 26) for each spring, both ends, positions and velocities (v += dx / h:
        XPBD's v = (x - x0) / h kept as a sum). The alive mask is the spring's share of a torn
        edge, scaling k and kd; a far end in the next lane is written one lane on."""
        n = ti.static(self.n)
        k, axis, block = ti.static(self.solve_order[r])
        fam = ti.static(self.stencil[k][2])
        L = self.real(self.stencil[k][3])
        prm = self.params
        h = prm.dt[None]
        kk = spring_stiffness(prm.k_family[None][fam], fam, L, self.features.membrane)
        stiff = kk > 0
        alpha, gamma = xpbd_compliance(ti.max(kk, EPS), prm.kd[None], h)
        span = ti.static(self.colour_span(axis, block))
        if ti.static(par):
            ti.loop_config(serialize=False)
        for a, bb in ti.ndrange(span[0], span[1]):
            ib, j = self.colour_chunk(a, bb, c, axis, block)
            if j < n:
                # two straight-line bodies, not a branch per read: LLVM vectorises within one
                if ti.static(self.stencil[k][0] == 0):      # along a row: never crosses
                    self.xpbd_spring(b, r, ib, j, h, alpha, gamma, stiff, keep, False)
                elif self.crosses(ib, k):
                    self.xpbd_spring(b, r, ib, j, h, alpha, gamma, stiff, keep, True)
                else:
                    self.xpbd_spring(b, r, ib, j, h, alpha, gamma, stiff, keep, False)

    @ti.func
    def xpbd_spring(self, b, r: ti.template(), ib, j, h, alpha, gamma, stiff,
                    keep: ti.template(), cross: ti.template()):
        """XPBD's update of solve_order[r]'s spring in chunk (ib, j) (xpbd_colour)."""
        n = ti.static(self.n)
        k = ti.static(self.solve_order[r][0])
        di, dj, fam = ti.static(self.stencil[k][0], self.stencil[k][1], self.stencil[k][2])
        L = self.real(self.stencil[k][3])
        gi, gj = ib + GHOST, j + GHOST
        q, jq = gi + di, gj + dj
        dx, dy, dz = self.up(b, X, ib, gj, k, cross)
        du, dv, dw = self.up(b, VX, ib, gj, k, cross)
        l2 = ti.max(dx * dx + dy * dy + dz * dz, EPS * EPS)
        inv = ti.rsqrt(l2)
        C = l2 * inv - L
        rate = h * (du * dx + dv * dy + dw * dz) * inv     # u . (x - x0), both ends
        wp, wq = self.w[gi, gj], self.w[q, jq]
        share = self.inside[di + GHOST, ib] * ti.select(0 <= j + dj < n, 1.0, 0.0)
        if ti.static(self.masked):
            share *= self.alive[k, ib, j]
        ok = (share > 0) & (wp + wq > 0)
        if ti.static(fam == Family.BEND and self.features.membrane):
            ok = ok & (C <= 0)           # a bend spring that only pushes
        lam = ti.zero(dx)
        if ti.static(keep):
            lam = self.lam[r, ib, j]
        dl = xpbd_dlambda(C, lam, rate, alpha, gamma, wp + wq, share)
        dl = ti.select(ok, dl, 0.0) * ti.select(stiff, 1.0, 0.0)
        if ti.static(keep):
            self.lam[r, ib, j] = lam + dl
        self.move_ends(b, k, ib, j, dl * inv, dx, dy, dz, wp, wq, h, cross, True)

    @ti.func
    def xpbd_extras(self, b, keep: ti.template()):
        """XPBD's update for the springs off the lanes, one by one (as XPBD.solve_spring)."""
        if ti.static(self.constrained):
            md, hand = self.model, self.hand
            h = self.params.dt[None]
            ti.loop_config(serialize=True)
            for e in range(self.n_ex[None]):
                s = self.ex_springs[e]
                if md.spring_alive[s]:
                    pa, pb = md.spring_a[s], md.spring_b[s]
                    wa, wb = hand.inv_mass(md.w, pa), hand.inv_mass(md.w, pb)
                    xa, va = self.get(b, pa)
                    xb, vb = self.get(b, pb)
                    L = md.spring_L[s]
                    k, kd = self.physics.spring_k_kd(s)
                    d = xa - xb
                    l = d.norm()
                    if push_only(md.spring_family[s], self.features.membrane) > 0 and l > L:
                        k = 0.0 * k
                    if l > 1e-12 and k > 0 and wa + wb > 0:
                        u = d / l
                        lam = 0.0 * l
                        if ti.static(keep):
                            lam = self.ex_lam[s]
                        alpha, gamma = xpbd_compliance(k, kd, h)
                        dl = xpbd_dlambda(l - L, lam, u.dot(h * (va - vb)), alpha, gamma, wa + wb,
                                          1.0)
                        if ti.static(keep):
                            self.ex_lam[s] = lam + dl
                        self.put(b, pa, xa + wa * dl * u, va + wa * dl * u / h)
                        self.put(b, pb, xb - wb * dl * u, vb - wb * dl * u / h)

    # ---- Provot's limit
    @ti.func
    def limit_colour(self, b, k: ti.template(), axis: ti.template(), c, par: ti.template()):
        """One colour of Provot's limit (Provot 1995): the stencil springs k, (i, j) to
        (i + di, j + dj), whose row (axis 0) or column (axis 1) has parity c; no two share a
        particle. Each spring longer than (1 + limit) L moves both ends back to that length,
        split by inverse mass (strain_correction), positions only (the velocities after the
        sweeps, limit_velocities). A spring whose far end lies in the next lane (the last row
        of a lane) writes that end's move to the next lane's first row, one lane on."""
        n = ti.static(self.n)
        L = self.real(self.stencil[k][3])
        h = self.params.dt[None]
        tau = self.params.strain_limit[None]
        lmax = (1.0 + tau) * L
        span = ti.static(self.colour_span(axis, 1))
        if ti.static(par):
            ti.loop_config(serialize=False)
        for a, bb in ti.ndrange(span[0], span[1]):
            ib, j = self.colour_chunk(a, bb, c, axis, 1)
            if j < n:                   # (odd n: j reaches n; `and` would read flag[ib, n])
                if self.flag[ib, j]:
                    # two straight-line bodies, not a branch per read: LLVM vectorises within one
                    if ti.static(self.stencil[k][0] == 0):      # along a row: never crosses
                        self.limit_spring(b, k, ib, j, lmax, h, False)
                    elif self.crosses(ib, k):
                        self.limit_spring(b, k, ib, j, lmax, h, True)
                    else:
                        self.limit_spring(b, k, ib, j, lmax, h, False)

    @ti.func
    def limit_spring(self, b, k: ti.template(), ib, j, lmax, h, cross: ti.template()):
        """Provot's correction of stencil spring k in chunk (ib, j) (limit_colour)."""
        n = ti.static(self.n)
        di, dj = ti.static(self.stencil[k][0], self.stencil[k][1])
        gi, gj = ib + GHOST, j + GHOST
        q, jq = gi + di, gj + dj
        dx, dy, dz = self.up(b, X, ib, gj, k, cross)
        l2 = ti.max(dx * dx + dy * dy + dz * dz, EPS * EPS)
        inv = ti.rsqrt(l2)
        over = l2 * inv - lmax
        wp, wq = self.w[gi, gj], self.w[q, jq]
        valid = (self.inside[di + GHOST, ib] * ti.select(0 <= j + dj < n, 1.0, 0.0)
                 * self.alive_of(k, ib, j))
        # strain_correction: dc = -(l - lmax) / (l (w_p + w_q)) x_pq
        cf = ti.select((over > 0) & (valid > 0) & (wp + wq > 0),
                       -over * inv / ti.max(wp + wq, EPS), 0.0)
        self.move_ends(b, k, ib, j, cf, dx, dy, dz, wp, wq, h, cross, False)

    @ti.func
    def limit_extras(self, b):
        """Provot's correction of the extras' in-plane springs, both ends' positions (as
        Physics.limit_spring; the velocities after the sweeps, limit_velocities)."""
        md, hand = self.model, self.hand
        tau = self.params.strain_limit[None]
        ti.loop_config(serialize=True)
        for e in range(self.n_limited[None]):
            s = self.ex_limited[e]
            if md.spring_alive[s]:
                pa, pb = md.spring_a[s], md.spring_b[s]
                wa, wb = hand.inv_mass(md.w, pa), hand.inv_mass(md.w, pb)
                xa, va = self.get(b, pa)
                xb, vb = self.get(b, pb)
                dc = strain_correction(xa, xb, wa, wb, md.spring_L[s], tau)
                if (dc != 0.0).any():
                    self.put(b, pa, xa + wa * dc, va)       # v: limit_velocities
                    self.put(b, pb, xb - wb * dc, vb)
                    for p in ti.static([pa, pb]):     # a grid end moved: its column's ghosts
                        if p < self.P0:
                            self.col_flag[p % self.n] = 1

    # ---- tears
    @ti.func
    def find_tears(self, b):
        """In-plane springs still past tear_strain after the limit (TearModel.find_pass's
        test), in the flagged chunks (no other can be that long) and off the lanes."""
        n = ti.static(self.n)
        md, tm = self.model, self.physics.tears
        eps = self.params.tear_strain[None]
        lim = (1.0 + eps) ** 2
        tm.start_candidates()
        self.found[None] = 0
        ti.loop_config(serialize=True)
        for ib, j in ti.ndrange(self.R, n):
            if eps > 0 and self.flag[ib, j]:
                gi, gj = ib + GHOST, j + GHOST
                for r, k in ti.static(enumerate(self.forward)):
                    o = ti.static(self.stencil[k])
                    di, dj = ti.static(o[0], o[1])
                    L = self.real(o[3])
                    q, jq = gi + di, gj + dj
                    dx, dy, dz = self.across(b, X, gi, gj, q, jq)
                    l2 = dx * dx + dy * dy + dz * dz
                    valid = (self.inside[di + GHOST, ib] * ti.select(0 <= j + dj < n, 1.0, 0.0)
                             * self.alive_of(k, ib, j))
                    hit = (valid > 0) & (l2 > lim * L * L)
                    if any_lane(hit):
                        # rare: the lanes one by one, a runtime loop (compiled once, not W times)
                        for l in range(self.W):
                            if hit[l] > 0:
                                p = self.particle(ib, j, l)
                                s = self.spring_of[r, p]
                                if s >= 0:
                                    self.add_candidate(s, ti.sqrt(l2[l]) / L - 1.0)
        ti.loop_config(serialize=True)
        for e in range(self.n_ex[None]):
            s = self.ex_springs[e]
            if eps > 0 and md.spring_alive[s]:
                t = tm.threshold(s, eps)
                xa, va = self.get(b, md.spring_a[s])
                xb, vb = self.get(b, md.spring_b[s])
                L = md.spring_L[s]
                d = xa - xb
                if t > 0 and d.dot(d) > (1.0 + t) ** 2 * L * L:
                    self.add_candidate(s, d.norm() / L - 1.0)

    @ti.func
    def add_candidate(self, s, e):
        self.physics.tears.add_candidate(s, e)
        self.found[None] = 1

    # ---- after a tear
    def sync(self, change):
        """Bring the lanes up to the tear model's edit: a stencil spring whose ends or life
        changed gets mask 0 (and, alive, joins the extras); springs made by the split join the
        extras. The masses and the copies' state come with the refresh after the edit."""
        # the tethers it cut (grid particles: copies have none), in the same launch
        cut = np.asarray(change.tethers_cut if self.tethered and change.tethers_cut else [-1],
                         np.int32)
        if not change.springs and cut[0] < 0:
            return
        md = self.model
        S0 = md.spring_count
        tm = self.physics.tears
        springs = sorted(change.springs)
        share = tm.share(springs)
        mask, value = [], []
        lives, ends, orig = tm.alive, tm.ends, self.orig
        for s, r in zip(springs, share):
            alive = bool(lives[s])
            moved = s >= S0 or (ends[s] != orig[s]).any() or s in change.detached
            if s < S0:
                # off the lanes once cut or moved; else its share of a torn edge (twins)
                mask.append(s)
                value.append(r if alive and not moved else 0.0)
            if alive and moved and s not in self.extra_set:
                self.extra_set.add(s)
                self.extra_springs.append(s)
        # one launch: the masks, the extras' new springs and their count
        first = self.ex_synced
        new = np.asarray(self.extra_springs[first:] or [-1], np.int32)
        count = 2 * len(mask)           # each spring at both its ends' chunks
        if mask:
            mask = np.asarray(mask, np.int32)
            parts = np.concatenate([self.orig[mask, 0], self.orig[mask, 1]]).astype(np.int32)
            slots = np.concatenate([self.slot_a[mask], self.slot_b[mask]]).astype(np.int32)
            values = np.tile(np.asarray(value, self.model.np_real), 2)
        else:
            parts, slots, values = (np.zeros(1, np.int32), np.zeros(1, np.int32),
                                    np.zeros(1, self.model.np_real))
        self._sync(parts, slots, values, count, new, first, len(self.extra_springs), cut)
        self.ex_synced = len(self.extra_springs)

    @ti.kernel
    @skips_taichi_cse
    def _sync(self, particles: ti.types.ndarray(), slots: ti.types.ndarray(),
              values: ti.types.ndarray(), count: ti.i32, new: ti.types.ndarray(), first: ti.i32,
              n_ex: ti.i32, cut: ti.types.ndarray()):
        if ti.static(self.tethered):
            ti.loop_config(serialize=True)
            for k in range(cut.shape[0]):
                if cut[k] >= 0:
                    gi, gj, l = self.lane_of(cut[k])
                    self.tlen[gi - GHOST, gj - GHOST][l] = 0.0
        if ti.static(self.masked):
            ti.loop_config(serialize=True)
            for k in range(count):
                gi, gj, l = self.lane_of(particles[k])
                self.alive[slots[k], gi - GHOST, gj - GHOST][l] = values[k]
                if values[k] != 1.0:
                    self.whole[gi - GHOST, gj - GHOST] = 0
        if first == 0:
            self.n_limited[None] = 0
        ti.loop_config(serialize=True)
        for k in range(n_ex - first):
            s = new[k]
            self.ex_springs[first + k] = s
            if self.model.spring_family[s] < Family.BEND:      # in-plane: Provot's
                self.ex_limited[self.n_limited[None]] = s
                self.n_limited[None] += 1
        self.n_ex[None] = n_ex


@ti.func
def any_lane(a):
    """A lane of the comparison vector a is set: ORed lane by lane, not a.max() over a
    running ti.max, which kept LLVM from vectorising the flag pass's arithmetic."""
    r = False
    for l in ti.static(range(a.n)):
        r = r | (a[l] != 0)
    return r


@ti.func
def shift(a, by: ti.template()):
    """Lanes moved by `by` (+1: lane l takes a[l - 1]); the lane shifted in is 0."""
    r = ti.zero(a)
    for l in ti.static(range(a.n)):
        if ti.static(0 <= l - by < a.n):
            r[l] = a[l - by]
    return r
