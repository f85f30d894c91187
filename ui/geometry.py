"""Static geometry every renderer draws the same way: ground tiles, collider spheres and boxes,
as triangle meshes (numpy arrays: positions, normals, colours, triangle indices)."""
import numpy as np

GROUND_A, GROUND_B = (0.78, 0.78, 0.76), (0.68, 0.68, 0.66)
COLLIDER = (0.5, 0.42, 0.8)
PIN = (0.15, 0.15, 0.18)
PIN_RADIUS = 0.012


def sphere(center, radius, color, rings=16, segments=24):
    th = np.linspace(0, np.pi, rings + 1)
    ph = np.linspace(0, 2 * np.pi, segments + 1)
    t, p = np.meshgrid(th, ph, indexing="ij")
    nrm = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    pos = np.asarray(center) + radius * nrm
    r, s = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = r * (segments + 1) + s
    b, c, d = a + segments + 1, a + 1, a + segments + 2
    tris = np.concatenate([np.stack([a, b, c], -1), np.stack([c, b, d], -1)]).reshape(-1, 3)
    return pos, nrm, np.tile(color, (len(pos), 1)), tris


def box(lo, hi, color):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pos, nrm, tris = [], [], []
    for axis in range(3):
        for side in (0, 1):
            u, v = [(a) for a in range(3) if a != axis]
            corners = []
            for cu, cv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                q = np.empty(3)
                q[axis] = (lo, hi)[side][axis]
                q[u] = (lo, hi)[cu][u]
                q[v] = (lo, hi)[cv][v]
                corners.append(q)
            base = len(pos)
            pos += corners
            nv = np.zeros(3)
            nv[axis] = 1 if side else -1
            nrm += [nv] * 4
            tris += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(pos), np.array(nrm), np.tile(color, (len(pos), 1)), np.array(tris)


def ground(height, extent=6.0, tiles=24):
    """A checker of flat tiles (each tile its own four vertices, so colours stay crisp)."""
    pos, tris, col = [], [], []
    edge = np.linspace(-extent, extent, tiles + 1)
    for a in range(tiles):
        for b in range(tiles):
            base = len(pos)
            pos += [(edge[a], height, edge[b]), (edge[a + 1], height, edge[b]),
                    (edge[a + 1], height, edge[b + 1]), (edge[a], height, edge[b + 1])]
            tris += [(base, base + 2, base + 1), (base, base + 3, base + 2)]
            col += [GROUND_A if (a + b) % 2 == 0 else GROUND_B] * 4
    pos = np.array(pos)
    return pos, np.tile((0.0, 1.0, 0.0), (len(pos), 1)), np.array(col), np.array(tris)


def static_meshes(scene, pins=()):
    """Everything that does not move, merged into one mesh: ground, colliders and the pins
    (small spheres at the pinned particles; pins never move)."""
    parts = [sphere(p, PIN_RADIUS, PIN, rings=6, segments=8) for p in pins]
    if scene.ground is not None:
        parts.append(ground(scene.ground))
    for s in scene.spheres:
        # drawn a hair smaller, as Taichi's example does, so contact does not flicker
        parts.append(sphere(s.center, s.radius * 0.97, COLLIDER))
    for b in scene.boxes:
        parts.append(box(b.lo, b.hi, COLLIDER))
    if not parts:
        return None
    pos, nrm, col, tris, offset = [], [], [], [], 0
    for p, n, c, t in parts:
        pos.append(p)
        nrm.append(n)
        col.append(c)
        tris.append(t + offset)
        offset += len(p)
    cat = lambda a: np.concatenate(a).astype(np.float32)  # noqa: E731
    return cat(pos), cat(nrm), cat(col), np.concatenate(tris).astype(np.int32)
