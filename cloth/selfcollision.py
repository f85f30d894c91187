"""Self-collision: the cloth against itself (seed section 4: "between different parts of the
cloth itself"), by constraint projection on positions (Mueller et al. 2007) between particles,
as Ten Minute Physics' lecture 15 does it.

Two particles that are not neighbours in the rest pose (rest distance over REST_FACTOR times
the thickness T, and over BEND_REACH grid spacings: the partners of a bend spring, which holds
their distance itself, never collide) may not come closer than T: each substep, after
Provot's limit and the tethers and before the colliders, every particle moves out of its
overlaps by its inverse-mass share, averaged over its contacts (Jacobi: per particle, so thread
order does not matter), and its velocity takes the same correction over h (as Provot's).
Split copies sit on their parent's rest position (rest distance 0), so they never repel it.

Neighbour lists come from a spatial hash rebuilt when a particle has moved more than
(r - T) / 2 since the last rebuild (and after a tear), so no pair that was beyond the search
radius r = RADIUS T comes within T unlisted: cells of size r (the 3 x 3 x 3 around a
particle's cell hold its sphere of radius r), a counting sort into one flat array (counts by
atomics, the scan and the fill serial) with each bucket then sorted by cell and index, so that
a cell's particles lie together; the search visits each pair of neighbouring cells once (a
cell and the 13 of its 26 neighbours that come after it), testing every pair of their
particles, and each particle's list is sorted by index at the end. The lists, and so the
motion, do not depend on the cell size (any cell at least r) or on the order of the search. A
particle with a neighbour
listed leaves each substep at most SPEED T / h fast (its velocity limited after the
projection), so it does not pass through a layer between two substeps; the others keep their
speed, so a blow-up far from any other layer is still reported, not hidden under the limit. A
list holds the MAX_NEIGHBOURS nearest (ties by index: the same whatever the cells); the pairs
left out are counted, and the simulation warns once.
"""
import numpy as np
import taichi as ti

from .physics import speed_cap

MAX_NEIGHBOURS = 48
RADIUS = 2.0            # the search radius over the thickness
SPEED = 0.25            # speed limit: SPEED * thickness a substep
REST_FACTOR = 1.5       # pairs this close (x thickness) in the rest pose never collide,
BEND_REACH = 2.05       # nor pairs this close (x the grid spacing): a bend spring's two ends
CELL_FACTOR = 1.0       # the hash's cell over the search radius (any >= 1: the same answer)


@ti.data_oriented
class SelfCollision:
    def __init__(self, model, state, params, hand, g, thickness):
        P = model.capacity
        self.model, self.state, self.params, self.hand = model, state, params, hand
        self.real = model.real
        self.thickness = float(thickness)
        self.radius = RADIUS * self.thickness
        self.slack = 0.5 * (self.radius - self.thickness)  # a move past it: the lists rebuilt
        # the rest distance at and under which a pair never collides
        self.near = max(REST_FACTOR * self.thickness, BEND_REACH * model.scene.spacing)
        self.cell = self.radius * max(CELL_FACTOR, 1.0)    # the search radius at least
        self.table = 1 << int(np.ceil(np.log2(max(2 * P, 2))))
        # rest positions: a split copy inherits its parent's (a kept per-particle field)
        self.rest = state.keep_per_particle(g.vector(3, model.real, P))
        self.cell_of = g.field(ti.i32, P)
        self.entry_x = g.vector(3, model.real, P)    # each entry's position and rest position,
        self.entry_rest = g.vector(3, model.real, P)  # in entry order (read in sequence)
        self.count = g.field(ti.i32, self.table)
        self.start = g.field(ti.i32, self.table + 1)
        self.entries = g.field(ti.i32, P)
        self.entry_cell = g.vector(3, ti.i32, P)    # each entry's cell
        self.run_end = g.field(ti.i32, P)           # at a cell's first entry: the end of its run
        self.nbr = g.field(ti.i32, (P, MAX_NEIGHBOURS))
        self.n_nbr = g.field(ti.i32, P)
        self.nbr_d2 = g.field(model.real, (P, MAX_NEIGHBOURS))     # (while a list is built)
        self.act = g.field(ti.i32, P)           # the particles with a neighbour listed, in order
        self.n_act = g.field(ti.i32, ())        # (the only ones the projection can move)
        self.slot = g.field(ti.i32, P)          # a listed particle's place in act
        # the listed pairs (a < c, by slot), in order; a list of c > a entries holds fewer
        # than MAX_NEIGHBOURS, so the pairs fit in P * MAX_NEIGHBOURS
        self.pair_a = g.field(ti.i32, P * MAX_NEIGHBOURS)
        self.pair_c = g.field(ti.i32, P * MAX_NEIGHBOURS)
        self.n_pairs = g.field(ti.i32, ())
        # by slot: the listed particles' positions and inverse masses (0: held, pinned), their
        # moves and contacts
        self.ax = g.vector(3, model.real, P)
        self.aw = g.field(model.real, P)
        self.dx = g.vector(3, model.real, P)
        self.hits = g.field(ti.i32, P)
        self.x_built = g.vector(3, model.real, P)  # positions at the last rebuild
        self.moved = g.field(ti.i32, ())            # 1: a particle moved past the slack since
        self.due = g.field(ti.i32, ())          # 1: rebuild at the next substep
        self.builds = g.field(ti.i32, ())       # rebuilds so far (how often: docs/physics/self-collision.md)
        self.epoch = g.field(ti.i32, ())        # rebuilds ever (reset() leaves it)
        self.build_n = g.field(ti.i32, ())      # particles to index this substep (0: none)
        self.dropped = g.field(ti.i32, ())      # pairs a full list could not hold, so far
        self.gap = g.field(ti.f64, ())
        self.warned = False

    def reset(self, rest):
        """The rest pose as built (every slot: Cloth.reset's padded copy); lists rebuilt at the
        next substep."""
        self.rest.from_numpy(rest)
        self.n_nbr.fill(0)
        self.n_act[None] = 0
        self.n_pairs[None] = 0
        self.dropped[None] = 0
        self.due[None] = 1
        self.builds[None] = 0
        self.warned = False

    def rebuild_soon(self):
        """A tear changed the particles: index them again at the next substep."""
        self.due[None] = 1

    def check_dropped(self):
        """One line, once, when a list overflowed; None otherwise."""
        d = self.dropped[None]
        if d and not self.warned:
            self.warned = True
            return (f"self-collision: {d} neighbour pairs dropped (more than {MAX_NEIGHBOURS} "
                    f"particles within {self.radius:.3g} m of one); lower self_thickness")
        return None

    # ---------------------------------------------------------------- the pass
    @ti.func
    def pass_(self):
        """Rebuild the lists when due, then project the overlaps (module docstring)."""
        self.measure_moves()
        self.plan()
        self.rebuild()
        self.gather_listed()
        self.project(ti.static(self.model.loops.heavy))
        self.apply_and_limit()

    @ti.func
    def rebuild(self):
        """The lists, where plan() found them due (else nothing)."""
        self.count_cells()
        self.scan_cells()
        self.fill_cells()
        self.sort_cells()
        self.gather_neighbours()
        self.list_active()

    @ti.func
    def measure_moves(self):
        """Has a particle moved past the slack since the last rebuild? (a plain store, rare:
        a float atomic max over every particle cost more than the projection)"""
        x = ti.static(self.state.x)
        self.start_moves()
        ti.loop_config(serialize=self.model.loops.light)
        for p in range(self.model.live_particles[None]):
            if self.past_slack((x[p] - self.built_at(p)).norm_sqr()):
                self.note_moved()

    # ---- the phases another layout runs (solvers/lanes.py: its chunks in place of the State)
    @ti.func
    def past_slack(self, d2):
        """A squared move since the last rebuild past the slack (scalars or SIMD lanes)."""
        return d2 > self.slack * self.slack

    @ti.func
    def built_at(self, p):
        """Particle p's position at the last rebuild (the move check's reference)."""
        return self.x_built[p]

    @ti.func
    def start_moves(self):
        """The move check begins: nothing past the slack yet (note_moved says otherwise)."""
        self.moved[None] = 0

    @ti.func
    def note_moved(self):
        self.moved[None] = 1

    @ti.func
    def building(self):
        """Particles to index this substep (plan's answer: the live ones, or 0): the layout
        puts their positions in the State before rebuild()."""
        return self.build_n[None]

    @ti.func
    def lists_epoch(self):
        """Rebuilds ever: a layout that maps slots to its own places redoes it when this moves."""
        return self.epoch[None]

    @ti.func
    def slot_of(self, p):
        """Particle p's slot in the lists, -1 if it has no neighbour listed."""
        return ti.select(self.n_nbr[p] > 0, self.slot[p], -1)

    @ti.func
    def listed(self):
        """The number of slots: particles with a neighbour listed, by index."""
        return self.n_act[None]

    @ti.func
    def particle_in(self, a):
        return self.act[a]

    @ti.func
    def load(self, a, x):
        """Slot a's position x and the inverse mass the projection uses (0: held or pinned)."""
        self.ax[a] = x
        self.aw[a] = self.hand.inv_mass(self.model.w, self.act[a])

    @ti.func
    def moves(self, a):
        """Does slot a's particle move (neither pinned nor held)?"""
        return self.aw[a] > 0

    @ti.func
    def move_of(self, a):
        """Slot a's move out of its overlaps (project's answer)."""
        return self.dx[a]

    @ti.func
    def plan(self):
        m = self.model
        ti.loop_config(serialize=True)
        for _ in range(1):
            if self.due[None] or self.moved[None]:
                self.build_n[None] = m.live_particles[None]
                self.due[None] = 0
                self.builds[None] += 1
                self.epoch[None] += 1
            else:
                self.build_n[None] = 0

    @ti.func
    def build_cells(self):
        """The table's cells to rebuild this substep: all of them, or none."""
        return ti.select(self.build_n[None] > 0, self.table, 0)

    @ti.func
    def cell_hash(self, c):
        # the classic primes' products, in 64 bits so none overflows (the low bits are the
        # 32-bit products', wrapped)
        u = c.cast(ti.u32).cast(ti.u64)
        h = (u[0] * ti.u64(92837111)) ^ (u[1] * ti.u64(689287499)) ^ (u[2] * ti.u64(283923481))
        return ti.cast(h & ti.u64(self.table - 1), ti.i32)

    @ti.func
    def cell_at(self, x):
        return ti.floor(x / self.cell).cast(ti.i32)

    @ti.func
    def count_cells(self):
        ti.loop_config(serialize=self.model.loops.light)
        for c in range(self.build_cells()):
            self.count[c] = 0
        ti.loop_config(serialize=self.model.loops.light)
        for p in range(self.build_n[None]):
            self.x_built[p] = self.state.x[p]
            h = self.cell_hash(self.cell_at(self.state.x[p]))
            self.cell_of[p] = h
            ti.atomic_add(self.count[h], 1)

    @ti.func
    def scan_cells(self):
        ti.loop_config(serialize=True)
        for c in range(self.build_cells()):
            if c == 0:
                self.start[0] = 0
            self.start[c + 1] = self.start[c] + self.count[c]
            self.count[c] = 0               # the fill's cursor now

    @ti.func
    def fill_cells(self):
        ti.loop_config(serialize=True)      # in particle order: each cell sorted by index
        for p in range(self.build_n[None]):
            h = self.cell_of[p]
            k = self.start[h] + self.count[h]
            self.entries[k] = p
            self.entry_x[k] = self.state.x[p]
            self.entry_rest[k] = self.rest[p]
            self.entry_cell[k] = self.cell_at(self.state.x[p])
            self.count[h] += 1

    @ti.func
    def sort_cells(self):
        """Each bucket by cell, then index (a stable insertion sort of the index-ordered fill:
        a bucket holds one cell but where two cells share it); then each cell's run's end, kept
        at its first entry (the search steps from cell to cell of a bucket by it)."""
        ti.loop_config(serialize=self.model.loops.heavy)
        for h in range(self.build_cells()):
            for k in range(self.start[h] + 1, self.start[h + 1]):
                j = k
                while j > self.start[h]:    # (Taichi's `and` would read entry start - 1)
                    if not cell_before(self.entry_cell[k], self.entry_cell[j - 1]):
                        break
                    j -= 1
                if j < k:                   # entry k moves down to j
                    e, x, r, c = (self.entries[k], self.entry_x[k], self.entry_rest[k],
                                  self.entry_cell[k])
                    i = k
                    while i > j:
                        self.entries[i] = self.entries[i - 1]
                        self.entry_x[i] = self.entry_x[i - 1]
                        self.entry_rest[i] = self.entry_rest[i - 1]
                        self.entry_cell[i] = self.entry_cell[i - 1]
                        i -= 1
                    self.entries[j], self.entry_x[j], self.entry_rest[j], self.entry_cell[j] = (
                        e, x, r, c)
            a = self.start[h]               # each cell's run: its end, at its first entry
            while a < self.start[h + 1]:
                b = a + 1
                while b < self.start[h + 1]:
                    if not (self.entry_cell[b] == self.entry_cell[a]).all():
                        break
                    b += 1
                self.run_end[a] = b
                a = b

    @ti.func
    def gather_neighbours(self):
        """Each particle's candidates within the search radius that are not rest neighbours.
        Each pair of neighbouring cells is visited once (a cell, then the 13 neighbours after
        it), each pair of their particles tested once and offered to both lists (serial; a
        full list keeps the nearest, so the order of offers does not matter); the lists are
        then sorted by index."""
        ti.loop_config(serialize=self.model.loops.light)
        for p in range(self.build_n[None]):
            self.n_nbr[p] = 0
        ti.loop_config(serialize=True)
        for h in range(self.build_cells()):
            a = self.start[h]
            while a < self.start[h + 1]:
                c = self.entry_cell[a]
                b = self.run_end[a]         # the cell's run in its bucket: [a, b)
                for i in range(a, b):       # pairs within the cell
                    p, xp, rp = self.entries[i], self.entry_x[i], self.entry_rest[i]
                    for j in range(i + 1, b):
                        self.test_pair(p, xp, rp, j)
                for o in range(13):         # a loop, not unrolled: its body compiled once
                    co = c + half_shell(o)
                    ho = self.cell_hash(co)
                    j0, e = self.start[ho], self.start[ho + 1]
                    while j0 < e:   # `and` does not short-circuit: it would read entry e
                        if (self.entry_cell[j0] == co).all():
                            break
                        j0 = self.run_end[j0]       # the bucket's next cell
                    if j0 < e:
                        j1 = self.run_end[j0]
                        for i in range(a, b):
                            p, xp, rp = self.entries[i], self.entry_x[i], self.entry_rest[i]
                            for j in range(j0, j1):
                                self.test_pair(p, xp, rp, j)
                a = b
        ti.loop_config(serialize=self.model.loops.heavy)
        for p in range(self.build_n[None]):
            self.sort_list(p, self.n_nbr[p])

    @ti.func
    def test_pair(self, p, xp, rp, j):
        """Particle p (at xp, rest position rp: its entry's, read once) and entry j: onto each
        other's lists if within the search radius and not rest neighbours."""
        d2 = (xp - self.entry_x[j]).norm_sqr()
        # both tests, then one branch (rarely taken): a pair within the radius is nearly
        # always a rest neighbour, and a branch on each test alone was mispredicted
        far = (rp - self.entry_rest[j]).norm_sqr() > self.near ** 2
        if (d2 < self.radius * self.radius) & far:
            q = self.entries[j]
            self.n_nbr[p] = self.offer(p, self.n_nbr[p], q, d2)
            self.n_nbr[q] = self.offer(q, self.n_nbr[q], p, d2)

    @ti.func
    def list_active(self):
        """The particles with a neighbour listed, in index order (serial: a run does not
        depend on threads); only they can be moved or slowed by the projection. Then the
        listed pairs by slot, each once, for the serial projection."""
        ti.loop_config(serialize=True)
        for p in range(self.build_n[None]):
            if p == 0:
                self.n_act[None] = 0
            if self.n_nbr[p] > 0:
                self.slot[p] = self.n_act[None]
                self.act[self.n_act[None]] = p
                self.n_act[None] += 1
        ti.loop_config(serialize=True)
        for _ in range(1):
            if self.build_n[None] > 0:
                self.n_pairs[None] = 0
        ti.loop_config(serialize=True)
        for a in range(ti.select(self.build_n[None] > 0, self.n_act[None], 0)):
            p = self.act[a]                 # each listed pair once, from its lower slot
            for i in range(self.n_nbr[p]):
                c = self.slot[self.nbr[p, i]]
                if c > a:
                    k = self.n_pairs[None]
                    self.pair_a[k], self.pair_c[k] = a, c
                    self.n_pairs[None] = k + 1

    @ti.func
    def offer(self, p, k, q, d2):
        """q, d2 (squared distance) onto p's list of k: appended while there is room, else in
        place of the farthest if nearer (ties by index) and counted as left out; so a full list
        holds the nearest whatever order the cells were read in. Returns the new length."""
        r = k
        if r < MAX_NEIGHBOURS:
            self.nbr[p, r], self.nbr_d2[p, r] = q, d2
            r += 1
        else:
            ti.atomic_add(self.dropped[None], 1)
            far = 0
            for j in range(1, r):
                if nearer(self.nbr_d2[p, far], self.nbr[p, far], self.nbr_d2[p, j], self.nbr[p, j]):
                    far = j
            if nearer(d2, q, self.nbr_d2[p, far], self.nbr[p, far]):
                self.nbr[p, far], self.nbr_d2[p, far] = q, d2
        return r

    @ti.func
    def sort_list(self, p, k):
        """Insertion sort of p's list by index."""
        for i in range(1, k):
            q = self.nbr[p, i]
            j = i - 1
            while j >= 0:
                if self.nbr[p, j] <= q:
                    break
                self.nbr[p, j + 1] = self.nbr[p, j]
                j -= 1
            self.nbr[p, j + 1] = q

    @ti.func
    def gather_listed(self):
        """The listed particles' positions and inverse masses (0: held or pinned) from the
        State into their slots (the lanes fill them from their own buffers instead)."""
        ti.loop_config(serialize=self.model.loops.light)
        for a in range(self.n_act[None]):
            self.load(a, self.state.x[self.act[a]])

    @ti.func
    def project(self, serial: ti.template()):
        """Each listed particle's move out of its overlaps, into its slot of dx: its
        inverse-mass share of each pair's correction, averaged over its contacts (Jacobi), from
        the slots' positions (ax, aw). Serial: each pair once, from its lower index, into both
        particles' sums, which then add up in the same order (by index: the slots are in index
        order) and so to the same bits as the parallel loop's one particle at a time."""
        if ti.static(serial):
            ti.loop_config(serialize=True)
            for a in range(self.n_act[None]):
                self.dx[a] = ti.Vector.zero(self.real, 3)
                self.hits[a] = 0
            ti.loop_config(serialize=True)
            for k in range(self.n_pairs[None]):     # in (a, c) order: the lists' order
                a, c = self.pair_a[k], self.pair_c[k]
                hit, d, d2 = self.overlap(a, c)
                if hit:
                    dist = ti.sqrt(d2)
                    if self.aw[a] > 0:
                        self.dx[a] += self.push(dist, self.aw[a], self.aw[c], d)
                        self.hits[a] += 1
                    if self.aw[c] > 0:
                        self.dx[c] += self.push(dist, self.aw[c], self.aw[a], -d)
                        self.hits[c] += 1
            ti.loop_config(serialize=True)
            for a in range(self.n_act[None]):
                self.dx[a] = self.dx[a] / ti.max(self.hits[a], 1)
        else:
            ti.loop_config(serialize=self.model.loops.heavy)
            for a in range(self.n_act[None]):
                p = self.act[a]
                acc = ti.Vector.zero(self.real, 3)
                hits = 0
                if self.aw[a] > 0:
                    for i in range(self.n_nbr[p]):
                        c = self.slot[self.nbr[p, i]]
                        hit, d, d2 = self.overlap(a, c)
                        if hit:
                            acc += self.push(ti.sqrt(d2), self.aw[a], self.aw[c], d)
                            hits += 1
                self.dx[a] = acc / ti.max(hits, 1)

    @ti.func
    def overlap(self, a, c):
        """Slots a and c closer than the thickness (and not on one spot), at least one free:
        (hit, x_a - x_c, its squared length; the root only where they hit)."""
        d = self.ax[a] - self.ax[c]
        d2 = d.norm_sqr()
        hit = ((self.aw[a] > 0) | (self.aw[c] > 0)) & (d2 < self.thickness ** 2) & (
            d2 > (1e-9 * self.thickness) ** 2)
        return hit, d, d2

    @ti.func
    def push(self, dist, wp, wq, d):
        """p's share of the pair's correction to distance T (Mueller et al. 2007)."""
        return (self.thickness - dist) * wp / (wp + wq) * d / dist

    @ti.func
    def apply_and_limit(self):
        m, st = self.model, self.state
        h = self.params.dt[None]
        ti.loop_config(serialize=m.loops.light)
        for a in range(self.n_act[None]):
            p = self.act[a]
            if self.moves(a):
                st.x[p], st.v[p] = self.moved_by(a, st.x[p], st.v[p], h)

    @ti.func
    def moved_by(self, a, x, v, h):
        """The x and v of the particle in slot a after its projection: moved by dx, v by
        dx / h, its speed then capped at SPEED thickness / h."""
        x1 = x + self.move_of(a)
        v1 = v + self.move_of(a) / h
        return x1, v1 * self.cap(v1.norm(), h)

    @ti.func
    def cap(self, speed, h):
        """The factor that caps a listed particle's speed at SPEED thickness / h (scalars or
        SIMD lanes: the lanes' pass applies it too)."""
        return speed_cap(speed, SPEED * self.thickness / h)

    # ---------------------------------------------------------------- stats
    @ti.kernel
    def smallest_gap(self) -> ti.f64:
        """The smallest distance between two particles that are not rest neighbours, over the
        lists (pairs within the search radius at the last rebuild); the radius if none."""
        m = self.model
        x = ti.static(self.state.x)
        self.gap[None] = self.radius
        for p in range(m.live_particles[None]):
            for i in range(self.n_nbr[p]):
                ti.atomic_min(self.gap[None], ti.f64((x[p] - x[self.nbr[p, i]]).norm()))
        return self.gap[None]


@ti.func
def half_shell(o):
    """The o-th (0-12) of the 13 neighbouring cells after a cell (lexicographic; the other 13
    see it as theirs): offsets 14-26 of the 3 x 3 x 3 block, numbered from 0 at (-1, -1, -1)
    with the last index fastest ((0, 0, 0) is number 13)."""
    k = o + 14
    return ti.Vector([k // 9 - 1, (k // 3) % 3 - 1, k % 3 - 1])


@ti.func
def cell_before(a, b):
    """Cell a before cell b (lexicographic)."""
    return a[0] < b[0] or (a[0] == b[0] and (a[1] < b[1] or (a[1] == b[1] and a[2] < b[2])))


@ti.func
def nearer(d2a, qa, d2b, qb):
    """Is (d2a, qa) nearer than (d2b, qb): the smaller squared distance, ties the smaller index."""
    return d2a < d2b or (d2a == d2b and qa < qb)
