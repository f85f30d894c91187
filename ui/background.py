"""The app's first frame compiled by the app itself in a second process, while a first window
stays live.

Taichi holds Python's lock while it compiles a kernel (the tear scene's frame: about 20 s on a
cold cache), so a window that compiles on its drawing thread cannot redraw and Escape waits.
Where no start ran here yet, or the last one's first frame blocked the window for WORTH_S or
more with its kernels from the cache (a start that compiled them leaves them for the next),
`python main.py ARGS` starts `main.py ARGS --app-child` at once: the real app, without a window
until its first frame is built, compiled and run. Meanwhile the first
process opens a window that draws the still cloth with a note of what compiles, lets the
camera move, and quits on Escape (ending the child). When the child's first frame is done it
asks for the view (Child.ready), opens its own window with it and says so (Child.shown); the
first window closes, and the first process waits for the child and exits with its code.
Nothing steps in the first window and the child is the whole run (its --stats, its
--record-input), so the motion and the recordings are a plain start's."""
import json
import os
import signal
import subprocess
import sys
import threading
import time

from cloth.runtime import Compiling, say, terminated

WORTH_S = 5.0           # a first frame that blocked the window less than this last time: no child
SWITCH = "TEARCLOTH_SECOND_PROCESS"  # "0": never (the tests' default), "1": always, else by WORTH_S
DRAW_S = 0.15           # the first window's pause between frames (the child has the cores)
CHILD_FLAG = "--app-child"
CHANNEL = "TEARCLOTH_APP_CHANNEL"    # the child's environment: the fd of its lines to the first
MAIN = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "main.py")


def app_key(args):
    """How long the app's first frame blocked its window is kept under this key (runtime.Compiling's
    file): what decides what it compiles, not the files it writes."""
    return "the app: " + json.dumps([getattr(args, k, None) for k in (
        "scene", "set", "fps", "compare", "lesson", "plots", "seed", "arch")])


def wanted(args):
    if os.name != "posix":              # (pass_fds, sessions)
        return False
    switch = os.environ.get(SWITCH, "auto")
    if switch in ("0", "1"):
        return switch == "1"
    last = Compiling.last(app_key(args))
    # a start that compiled its kernels leaves them in the cache: the next one loads them
    return last is None or last["seconds"] >= WORTH_S and not last.get("cold")


def remember(args, seconds, cold):
    """The first frame's time; cold: it compiled what it ran (nothing was filed for it)."""
    Compiling.remember(app_key(args), seconds, cold=cold)


class Compiler:
    """The first process's view of the child. state: "compiling", "ready" (its first frame is
    done: it waits for the view), "shown" (its window is open) or "ended" (it exited first)."""

    def __init__(self, argv):
        read, write = os.pipe()
        self.t0, self.state = time.perf_counter(), "compiling"
        self.frames, self.gap, self.drawn_at = 0, 0.0, None
        self.what, self.hint, self.sent = "the app", "", False
        self.child = subprocess.Popen(
            [sys.executable, MAIN, *argv, CHILD_FLAG],          # (in the user's folder)
            stdin=subprocess.PIPE, pass_fds=(write,), env=dict(os.environ, **{CHANNEL: str(write)}),
            text=True, start_new_session=True)
        os.close(write)
        self.lines = os.fdopen(read)
        say(f"the app compiles in a second process (pid {self.child.pid}) while this window "
            f"draws the cloth; it takes over when its first frame is done")
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.lines:
            if line.strip() in ("ready", "shown"):
                self.state = line.strip()
        self.state = "ended" if self.state != "shown" else self.state

    def drawing(self):
        """Counts the first window's frames (and the longest time between two)."""
        now = time.perf_counter()
        if self.drawn_at is not None:
            self.gap = max(self.gap, now - self.drawn_at)
        self.drawn_at, self.frames = now, self.frames + 1

    def handed(self):
        say(f"window: handed over to the second process after {time.perf_counter() - self.t0:.1f} s, "
            f"{self.frames} frames drawn meanwhile (at most {self.gap:.2f} s apart)")

    def compiles(self, what, hint):
        """What the child compiles and how long it took last time, in words (for note())."""
        self.what, self.hint = what, hint

    def note(self):
        return (f"compiling {self.what} ({self.hint}): {time.perf_counter() - self.t0:.0f} s so "
                f"far, in a second process; this window stays live (Esc quits) and hands over "
                f"when it is done")

    def hand_over(self, view):
        """The view for the child's window, once (when it is ready)."""
        if self.sent:
            return
        self.sent = True
        try:
            self.child.stdin.write(json.dumps(view) + "\n")
            self.child.stdin.flush()
        except OSError:                     # (it has gone)
            pass

    def stop(self):
        """Ends the child (SIGTERM: it keeps what it compiled in the cache)."""
        if self.child.poll() is None:
            try:
                self.child.terminate()
            except OSError:
                pass

    def wait(self):
        """The child's exit code once it ends. It runs in a session of its own (a terminal's
        Ctrl-C reaches this process only), so an interrupt here is passed on once: SIGTERM as
        SIGTERM, Ctrl-C as SIGINT."""
        while True:
            try:
                code = self.child.wait()
                return 128 - code if code < 0 else code     # (killed by signal N: 128 + N)
            except KeyboardInterrupt:
                self.interrupt()

    def interrupt(self):
        """Passes an interrupt of this process on to the child (SIGTERM as SIGTERM, Ctrl-C as SIGINT)."""
        if self.child.poll() is None:
            self.child.send_signal(signal.SIGTERM if terminated() else signal.SIGINT)


class Child:
    """The child's side: its lines to the first process, and the view it gets back."""

    def __init__(self, fd):
        self.out = os.fdopen(int(fd), "w")

    @staticmethod
    def of_environment():
        fd = os.environ.pop(CHANNEL, None)
        return Child(fd) if fd else None

    def ready(self):
        """Says the first frame is done; the view the first window has (None if it has gone:
        its end closes the pipe)."""
        try:
            self.out.write("ready\n")
            self.out.flush()
        except OSError:
            return None
        line = sys.stdin.readline()
        return json.loads(line) if line.strip() else None

    def shown(self):
        try:
            self.out.write("shown\n")
            self.out.close()
        except OSError:
            pass
