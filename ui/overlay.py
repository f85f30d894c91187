"""What headless frames get drawn over them (the window shows the same through ImGui and the
canvas): a lesson's title and its "what to look for" line at the top, each copy's label over
its part of the picture (--compare), and the live plots. Pillow on the numpy frame."""
import textwrap

import numpy as np
from PIL import Image, ImageDraw

from .plots import LivePlots

INK, PAPER, ALARM = (20, 20, 24), (255, 255, 255), (200, 30, 20)


class Overlay:
    """overlay(image, rows) -> image; rows are the frame's stats rows, one a copy."""

    def __init__(self, copies=1, plots=False, title=None, look_for=None, labels=None):
        self.title, self.look_for = title, look_for
        self.labels = list(labels or [])
        self.alarms = {}                    # copy -> "blew up at frame N"
        self.plots = None
        if plots:
            w = 1.0 / copies        # one copy: the corner; more: along the bottom of each
            self.plots = [LivePlots()] if copies == 1 else [
                LivePlots(box=(k * w + 0.01 * w, 0.02, 0.98 * w, 0.36)) for k in range(copies)]

    def add_rows(self, rows):
        for k, row in enumerate(rows):
            k = row.get("copy", k)
            if self.plots and row.get("finite", True):
                self.plots[k].add(row)

    def __call__(self, image, rows=()):
        self.add_rows(rows)
        if self.plots:
            for p in self.plots:
                image = p.draw_numpy(image)
        if not (self.title or self.labels):
            return image
        im = Image.fromarray(np.ascontiguousarray(image))
        d = ImageDraw.Draw(im)
        W, H = im.size
        y = 4
        if self.title:
            lines = [self.title] + textwrap.wrap(f"look for: {self.look_for}", max(20, W // 7))
            box_h = 4 + 12 * len(lines)
            d.rectangle([0, 0, W, box_h + 4], fill=PAPER)
            for line in lines:
                d.text((6, y), line, fill=INK)
                y += 12
            y += 6
        n = max(1, len(self.labels))
        for k, label in enumerate(self.labels):
            x = int(k * W / n) + 6
            d.text((x, y), label, fill=INK)
            if k in self.alarms:
                d.text((x, y + 12), self.alarms[k], fill=ALARM)
        return np.asarray(im)
