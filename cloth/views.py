"""What the window and the recorder read (float32 copies for drawing, strain colours) and ask
(which particle lies under the cursor's ray). Read-only: nothing here changes the physics."""
import numpy as np
import taichi as ti

from .model import Family


@ti.data_oriented
class Views:
    def __init__(self, model, state, stencil, g):
        self.model, self.state = model, state
        self.stencil = stencil          # read for strain colours where no spring lists exist
        P = model.capacity
        self.render_x = g.vector(3, ti.f32, P)
        self.render_n = g.vector(3, ti.f32, P)
        self.render_color = g.vector(3, ti.f32, P)
        self.pick_key = g.field(ti.i64, ())

    @ti.kernel
    def update_render(self, strain_colors: ti.i32, tear_strain: ti.f32):
        """Float32 copies for drawing; colour = checker, or strain from blue (rest) to red
        (the tear threshold)."""
        m, st = self.model, self.state
        ti.loop_config(serialize=m.loops.heavy)
        for p in range(m.live_particles[None]):
            self.render_x[p] = ti.cast(st.x[p], ti.f32)
            self.render_n[p] = ti.cast(st.normal[p], ti.f32).normalized()
            c = m.base_color[p]
            if strain_colors:
                e = 0.0
                if ti.static(not m.spring_lists):
                    e = self.stencil_strain(p)
                for k in range(ti.static(m.max_springs if m.spring_lists else 0)):
                    code = m.adj[p, k]
                    if code >= 0:
                        s = code >> 1
                        if m.spring_alive[s] and m.spring_family[s] == Family.STRUCTURAL:
                            d = (st.x[m.spring_a[s]] - st.x[m.spring_b[s]]).norm()
                            e = ti.max(e, ti.cast(d / m.spring_L[s] - 1.0, ti.f32))
                r = ti.min(ti.max(e / tear_strain, 0.0), 1.0)
                c = (1.0 - r) * ti.Vector([0.2, 0.45, 0.95]) + r * ti.Vector([0.95, 0.15, 0.1])
            self.render_color[p] = c

    @ti.func
    def stencil_strain(self, p):
        """Largest strain of p's structural springs, read from the grid stencil."""
        n, x = ti.static(self.model.n, self.state.x)
        i, j = p // n, p % n
        e = 0.0
        for o in ti.static(self.stencil):
            if ti.static(o[2] == Family.STRUCTURAL):
                if 0 <= i + o[0] < n and 0 <= j + o[1] < n:
                    d = (x[p] - x[p + o[0] * n + o[1]]).norm()
                    e = ti.max(e, ti.cast(d / self.model.real(o[3]) - 1.0, ti.f32))
        return e

    def origins(self):
        """For each live particle, the particle of the topology as built that it descends from
        (itself, or a split copy's first parent), -1 where no triangle holds it. Tearing moves
        a triangle's corner to a copy but never renumbers or reorders triangles, so corner k of
        triangle t always descends from top.triangles[t, k]."""
        live, T = self.model.live_particles[None], self.model.triangle_count
        out = np.full(live, -1, np.int32)
        if T:
            out[self.model.tri.to_numpy()[: 3 * T]] = self.model.top.triangles.ravel()
        return out

    @ti.kernel
    def pick_triangle(self, o: ti.types.vector(3, ti.f32), d: ti.types.vector(3, ti.f32)) -> ti.i64:
        """Nearest triangle hit by the ray o + t d (Moeller-Trumbore), as a key
        (distance bits << 32 | triangle), the largest i64 on a miss. Packing the distance in the
        high bits lets atomic_min pick the nearest hit whatever the thread order."""
        m = self.model
        x = ti.static(self.state.x)
        self.pick_key[None] = ti.i64(0x7FFFFFFFFFFFFFFF)
        for t in range(m.triangle_count):
            a = ti.cast(x[m.tri[3 * t]], ti.f32)
            e1 = ti.cast(x[m.tri[3 * t + 1]], ti.f32) - a
            e2 = ti.cast(x[m.tri[3 * t + 2]], ti.f32) - a
            pv = d.cross(e2)
            det = e1.dot(pv)
            if ti.abs(det) > 1e-12:
                tv = o - a
                u = tv.dot(pv) / det
                qv = tv.cross(e1)
                v = d.dot(qv) / det
                dist = e2.dot(qv) / det
                if u >= 0 and v >= 0 and u + v <= 1 and 0 < dist < 1000.0:
                    q = ti.cast(dist / 1000.0 * 2147483647.0, ti.i64)
                    ti.atomic_min(self.pick_key[None], (q << 32) | ti.cast(t, ti.i64))
        return self.pick_key[None]

    def pick(self, origin, direction):
        """The particle under a ray: the vertex nearest the hit point of the nearest triangle
        hit, or None on a miss."""
        d = np.asarray(direction, np.float32)
        key = self.pick_triangle(np.asarray(origin, np.float32), d / np.linalg.norm(d))
        if key == 0x7FFFFFFFFFFFFFFF:
            return None
        t = key & 0xFFFFFFFF
        verts = self.model.tri.to_numpy()[3 * t: 3 * t + 3]
        x = self.state.x.to_numpy()[verts].astype(np.float64)
        hit = np.asarray(origin) + ((key >> 32) / 2147483647.0 * 1000.0) * d / np.linalg.norm(d)
        return int(verts[np.argmin(np.linalg.norm(x - hit, axis=1))])
