"""Headless recording: simulate, render and write frame by frame to MP4 or GIF with imageio.
Ctrl-C or an instability closes the file properly, so every frame written stays playable."""
import contextlib
import signal
import sys
import threading
import time

import imageio.v2 as imageio

from cloth.script import DragScript
from cloth.sim import Unstable

from .stats import open_stats

EXIT_OK, EXIT_UNSTABLE, EXIT_INTERRUPTED = 0, 1, 130


def open_writer(path, fps):
    if str(path).lower().endswith(".gif"):
        return imageio.get_writer(path, mode="I", duration=1000.0 / fps, loop=0)
    return imageio.get_writer(path, fps=fps, codec="libx264", quality=8,
                              pixelformat="yuv420p", macro_block_size=1)


@contextlib.contextmanager
def interrupt_after():
    """Ctrl-C (and SIGTERM, which main.py turns into one) waits until the block is done, then
    raises. imageio's ffmpeg writer kills ffmpeg when a KeyboardInterrupt lands inside its frame
    write (its generator sees a BaseException), and a killed ffmpeg leaves an MP4 without its
    index: every frame lost, not one."""
    main = threading.current_thread() is threading.main_thread()
    # a signal ignored (SIGINT in a shell's background job) or handled outside Python is left be
    held = [n for n in (signal.SIGINT, signal.SIGTERM) if main and callable(signal.getsignal(n))]
    if not held:
        yield
        return
    old, caught = {n: signal.getsignal(n) for n in held}, []
    for n in held:
        signal.signal(n, lambda signum, _frame: caught.append(signum))
    try:
        yield
    finally:
        for n in held:
            signal.signal(n, old[n])
    for n in dict.fromkeys(caught):     # the handler that was there gets it now
        signal.raise_signal(n)


def append_frame(writer, image):
    with interrupt_after():
        writer.append_data(image)


class Progress:
    def __init__(self, total, out=sys.stderr):
        self.total, self.out, self.tty = total, out, out.isatty()
        self.shown = -1

    def __call__(self, done):
        pct = 100 * done // self.total
        if self.tty:
            bar = "#" * (pct // 4)
            self.out.write(f"\r[{bar:<25}] {done}/{self.total} frames")
            if done == self.total:
                self.out.write("\n")
            self.out.flush()
        elif pct // 25 != self.shown:
            self.shown = pct // 25
            print(f"recorded {done}/{self.total} frames", file=self.out, flush=True)


class ScriptDriver:
    """Drives a cloth with its scene's scripted drags."""

    def __init__(self, cloth):
        self.cloth = cloth
        self.script = DragScript(cloth, cloth.scene.drags)
        self.camera_orbit = None

    def before_frame(self):
        self.script.before_frame()

    def step(self):
        self.cloth.step()

    def rows(self):
        return [stats_row(self.cloth)]


def stats_row(cloth, **extra):
    """The cloth's stats row with the integrator it ran (figures colour it from the registry)."""
    return dict(cloth.stats(), integrator=cloth.params.integrator, **extra)


class ReplayDriver:
    """Drives a Session with recorded input events."""

    def __init__(self, session, events):
        from cloth.session import Replay
        self.session, self.replay = session, Replay(session, events)

    @property
    def cloth(self):
        return self.session.cloth

    @property
    def camera_orbit(self):
        return self.session.orbit

    def before_frame(self):
        self.replay.before_frame()

    def step(self):
        self.session.step()

    def rows(self):
        return [stats_row(self.cloth)]


def record(driver, make_view, camera, frames, out, fps, stats_path=None, log=sys.stderr,
           export=None, overlay=None):
    """Write exactly `frames` frames (fewer only when interrupted or unstable); returns the
    contract's exit code. make_view(cloth) -> (Frame, renderer), called again when a replay
    switches scene (a reset keeps the cloth: its Frame sees the new topology version);
    `export` (a MeshExporter) gets each frame's mesh; `overlay(image, rows)` draws over each
    frame (live plots, lesson text, labels) and gets the frame's stats rows (driver.rows():
    one, or one a copy with --compare)."""
    from .camera import Orbit
    stats = open_stats(stats_path)
    writer = open_writer(out, fps)
    progress = Progress(frames, log)
    written, code = 0, EXIT_OK
    cloth, (frame, renderer) = driver.cloth, make_view(driver.cloth)
    try:
        for k in range(frames):
            t0 = time.perf_counter()
            if k > 0:       # frame 0 shows the initial state
                driver.before_frame()
                driver.step()
            t1 = time.perf_counter()
            if driver.cloth is not cloth:
                cloth, (frame, renderer) = driver.cloth, make_view(driver.cloth)
            if driver.camera_orbit:
                Orbit.from_dict(driver.camera_orbit).apply(camera)
            frame.update()
            image = renderer.render(camera)
            t2 = time.perf_counter()
            rows = driver.rows() if (stats or overlay) else []
            if overlay:
                image = overlay(image, rows)
            append_frame(writer, image)
            if export:
                export.write(cloth, written)
            written += 1
            for row in rows if stats else ():
                row.update(sim_ms=1e3 * (t1 - t0), render_ms=1e3 * (t2 - t1))
                stats.write(row)
            progress(written)
    except Unstable as e:
        print(f"\n{e}; the video keeps the {written} frames before it", file=log)
        code = EXIT_UNSTABLE
    except KeyboardInterrupt:
        print(f"\ninterrupted: {written} frames kept in {out}", file=log)
        code = EXIT_INTERRUPTED
    finally:
        try:
            with interrupt_after():     # a second Ctrl-C waits for ffmpeg to finish the file
                writer.close()
        except KeyboardInterrupt:
            code = EXIT_INTERRUPTED
        if stats:
            stats.close()
        if export:
            export.close()
    if code == EXIT_OK:
        print(f"wrote {written} frames to {out}", file=log)
    return code
