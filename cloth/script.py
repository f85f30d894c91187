"""Plays a scene's scripted drags (cloth.Drag) against the simulation clock, frame by frame:
the same code serves headless recording and the app."""
import numpy as np


class DragScript:
    def __init__(self, cloth, drags):
        self.cloth, self.drags = cloth, sorted(drags, key=lambda d: d.start)
        self.active, self.start_pos, self.done = None, None, set()

    def before_frame(self):
        """Grab, move or release according to the time at the end of the coming frame."""
        c = self.cloth
        t = c.time + c.params.substeps * c.params.dt
        for k, d in enumerate(self.drags):
            if k in self.done:
                continue
            if self.active is None and t >= d.start:
                p = c.particle_at(*d.grab)
                if c.grab(p, d.radius):
                    self.active, self.start_pos = k, np.array(c.x[p], float)
                else:
                    self.done.add(k)
            if self.active == k:
                s = min(1.0, (t - d.start) / max(d.end - d.start, 1e-9))
                c.drag_to(self.start_pos + s * np.asarray(d.offset, float))
                if t >= d.end:
                    self.done.add(k)
                    self.active = None
                    self._pending_release = d.release
                    return
        if getattr(self, "_pending_release", False):
            c.release()
            self._pending_release = False
