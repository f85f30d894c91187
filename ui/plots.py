"""Live plots drawn into the picture itself (ImGui panels do not reach headless frames): kinetic,
potential and total energy, max strain and torn springs over the last few seconds, in three
small panels in the bottom-right corner.

The curves are computed once, in normalised window coordinates (0-1, y up, as GGUI's canvas
takes them), and drawn two ways: into a numpy frame with Pillow (headless video, after either
renderer's readback, so both renderers get the same pixels) and with one canvas.triangles draw in
the window (GGUI 1.7.4 has no way to draw a numpy image over the 3-D scene)."""
from collections import deque

import numpy as np
import taichi as ti
from PIL import Image, ImageDraw

# (stats key, label, RGB 0-1, the colour in words for the window's legend); total = KE + PE,
# drawn first and wider, so that PE (often nearly all of it) shows inside it
CURVES = (("total", "E", (0.10, 0.10, 0.10), "black"),
          ("potential_energy", "PE", (0.13, 0.40, 0.67), "blue"),
          ("kinetic_energy", "KE", (0.84, 0.19, 0.15), "red"),
          ("max_strain", "max strain", (0.90, 0.55, 0.0), "orange"),
          ("torn", "torn", (0.46, 0.16, 0.51), "purple"))
WIDE = {"total"}
PANELS = (("energy (J)", (0, 1, 2)), ("max strain", (3,)), ("torn", (4,)))
BOX = (0.60, 0.02, 0.39, 0.42)      # x, y (bottom), width, height: normalised, y up
PANEL_BG = (1.0, 1.0, 1.0)
FRAME = (0.35, 0.35, 0.35)


class LivePlots:
    def __init__(self, seconds=4.0, box=BOX, capacity=1024):
        self.seconds, self.box = seconds, box
        self.rows = deque(maxlen=capacity)
        self._lines = None          # GGUI fields, made on the first canvas draw

    def clear(self):
        self.rows.clear()

    def add(self, row):
        """One stats row (the contract's keys); a row from before the last one (a reset)
        starts the plot again."""
        if self.rows and row["t"] < self.rows[-1][0]:
            self.rows.clear()
        total = row["kinetic_energy"] + row["potential_energy"]
        self.rows.append((float(row["t"]), *(float(total if key == "total" else row[key])
                                             for key, *_ in CURVES)))

    def panels(self):
        """[(rect, [(points (N, 2), rgb, wide)], [(label, value, rgb)], title)] in normalised coordinates,
        each panel scaled to its curves' range over the window of time shown."""
        x0, y0, w, h = self.box
        ph = h / len(PANELS)
        data = np.array(self.rows, float).reshape(-1, 1 + len(CURVES))
        if len(data):
            data = data[data[:, 0] >= data[-1, 0] - self.seconds]
        out = []
        for k, (title, idx) in enumerate(PANELS):
            top = y0 + h - k * ph
            rect = (x0, top - ph + 0.006, w, ph - 0.012)
            curves, labels = [], []
            if len(data) > 1:
                t = data[:, 0]
                ys = data[:, [1 + i for i in idx]]
                lo, hi = float(np.nanmin(ys)), float(np.nanmax(ys))
                if k > 0:                   # strain and torn from 0: their noise stays small
                    lo = min(lo, 0.0)
                # energies: at least 2 % of their size, or round-off fills the panel
                span = max(hi - lo, 0.02 * max(abs(hi), abs(lo)), 1e-9)
                tx = (t - max(t[0], t[-1] - self.seconds)) / self.seconds   # grows, then scrolls
                for j, i in enumerate(idx):
                    u = rect[0] + 0.03 * w + tx * 0.94 * rect[2]
                    v = rect[1] + 0.12 * rect[3] + (ys[:, j] - lo) / span * 0.68 * rect[3]
                    curves.append((np.stack([u, v], 1), CURVES[i][2], CURVES[i][0] in WIDE))
            last = data[-1] if len(data) else None
            for i in idx:
                labels.append((CURVES[i][1], None if last is None else float(last[1 + i]),
                               CURVES[i][2]))
            out.append((rect, curves, labels, title))
        return out

    # ------------------------------------------------------------ headless: into the frame
    def draw_numpy(self, image):
        """Draw onto an (H, W, 3) uint8 frame (row 0 on top); returns a new array."""
        H, W = image.shape[:2]
        im = Image.fromarray(image)
        d = ImageDraw.Draw(im)

        def px(u, v):
            return u * W, (1.0 - v) * H
        rgb8 = lambda c: tuple(int(255 * x + 0.5) for x in c)  # noqa: E731
        for rect, curves, labels, title in self.panels():
            x, y, w, h = rect
            (l, b), (r, t) = px(x, y), px(x + w, y + h)
            d.rectangle([l, t, r, b], fill=rgb8(PANEL_BG), outline=rgb8(FRAME))
            for pts, col, wide in curves:
                d.line([px(u, v) for u, v in pts], fill=rgb8(col), width=5 if wide else 2)
            d.text((l + 3, t + 1), "  ".join(n if v is None else f"{n} {v:.3g}"
                                             for n, v, _ in labels), fill=rgb8(FRAME))
        return np.asarray(im)

    # ------------------------------------------------------------ the window: GGUI canvas
    def draw_canvas(self, canvas, width, height):
        """Everything in one canvas.triangles draw: the panels' backgrounds, their frames and the
        curves as quads a segment (in a field allocated once; the slots a curve does not use
        are degenerate). Widths in pixels: at least 2 and 5, or thin lines miss every pixel
        centre. One draw because each of GGUI's canvas draws costs about 1.2 ms on lavapipe
        whatever its size (seven draws took 34 ms frames to 23); colours go per vertex because
        a uniform colour that changes between draws recompiles lavapipe's shader and leaks
        about 0.2 MB a draw (measured: 0.9 MB a frame, flat with per-vertex colours)."""
        panels = self.panels()
        seg = self.rows.maxlen - 1          # segments a curve's slot holds
        if self._lines is None:
            colours = [np.tile(PANEL_BG, (6 * len(PANELS), 1)), np.tile(FRAME, (24 * len(PANELS), 1))]
            colours += [np.tile(c[2], (6 * seg, 1)) for c in CURVES]
            colours = np.concatenate(colours).astype(np.float32)
            self._lines = ti.Vector.field(2, ti.f32, len(colours))
            self._colours = ti.Vector.field(3, ti.f32, len(colours))
            self._colours.from_numpy(colours)
        size = np.array([max(width, 1), max(height, 1)], float)
        bg, edges, slots = [], [], {k: np.zeros((0, 2)) for k in range(len(CURVES))}
        for (x, y, w, h), curves, _, _ in panels:
            a, b, c, e = (x, y), (x + w, y), (x + w, y + h), (x, y + h)
            bg += [a, b, c, a, c, e]
            edges.append(np.array([a, b, b, c, c, e, e, a], float))
            for pts, col, wide in curves:
                k = next(i for i, cv in enumerate(CURVES) if cv[2] == col)
                slots[k] = quads(pts[-(seg + 1):], 5.0 if wide else 2.5, size)
        parts = [np.array(bg, float).reshape(-1, 2),
                 quads(np.concatenate(edges), 1.5, size, pairs=True) if edges else np.zeros((0, 2))]
        parts += [np.concatenate([slots[k], np.zeros((6 * seg - len(slots[k]), 2))]) for k in slots]
        self._lines.from_numpy(np.concatenate(parts).astype(np.float32))
        canvas.triangles(self._lines, per_vertex_color=self._colours)


def quads(points, px, size, pairs=False):
    """Two triangles (six vertices) for each segment of a polyline (or, `pairs`, of each pair
    of points), `px` pixels wide, in normalised window coordinates of a window `size` pixels."""
    p = np.asarray(points, float) * size
    a, b = (p[0::2], p[1::2]) if pairs else (p[:-1], p[1:])
    d = b - a
    n = np.stack([-d[:, 1], d[:, 0]], 1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.maximum(length, 1e-12), 0.0) * (0.5 * px)
    q = np.stack([a - n, b - n, b + n, a - n, b + n, a + n], 1).reshape(-1, 2)
    return q / size
