"""A run driven by input events (grab, drag, release, cut, parameter changes, reset, scene, camera),
each applied before a given simulated frame. A parameter change that decides what the cloth
compiles (REBUILD_KEYS: self-collision, the tear model) starts a new cloth with it, from the scene's start. The app records what it applies; a replay applies
the same events at the same frames, and since the step is deterministic, gives the same motion.

Input file (JSON lines): a header {"tearcloth_input": 1, "scene", "sets", "seed",
"interactive", "frames"}, then one event a line {"tick": frame, "type": ..., ...}.
"""
import dataclasses
import json

from .scene import SceneError
from .sim import Cloth

FORMAT = 1
TYPES = ("grab", "drag", "release", "cut", "set", "reset", "scene", "camera")
# keys a "set" cannot change in a running cloth, since they decide what it compiles: setting one
# builds a new cloth with the values, from the scene's start (as a scene switch does)
REBUILD_KEYS = ("self_collision", "tear_model")


def rebuilds(values):
    """Does a "set" of these values need a new cloth (REBUILD_KEYS)?"""
    return any(k in REBUILD_KEYS for k in values)


class Session:
    def __init__(self, scene, seed=0, interactive=True, sets=(), record=False, loader=None):
        self.seed, self.interactive, self.sets = seed, interactive, list(sets)
        self.first_scene = scene
        self.loader = loader            # name -> Scene, for scene switches
        self.record = record
        self.events = []
        self.tick = 0                   # simulated frames since the start, across resets
        self.orbit = None               # the latest camera event, for replays
        self.starts = 0                 # resets and scene loads so far (the app re-frames on one)
        self.load(scene)

    def load(self, scene):
        self.drop_cloth()
        self.scene = scene
        self.cloth = self.make_cloth(scene)
        self.starts += 1

    def make_cloth(self, scene):
        return Cloth(scene, seed=self.seed, interactive=self.interactive)

    def reset(self):
        """Back to the scene's start in the same cloth: Cloth.reset undoes the tears, the hand
        and the values set since, and the run from there is a new cloth's bit for bit; the
        compiled kernels stay (a new cloth compiles its own: seconds on the tear scene)."""
        self.cloth.reset()
        self.starts += 1

    def close(self):
        self.drop_cloth()

    def drop_cloth(self):
        """Free the cloth a scene switch replaces, now: left to the garbage
        collector, its fields went whenever a collection ran, and freeing a field tree makes
        Taichi compile the live cloth's kernels again (a stall of about a second, some frames
        after the switch, in the middle of a drag)."""
        old = getattr(self, "cloth", None)
        if old is not None:
            self.cloth = None
            old.close()

    def apply(self, kind, **data):
        if kind not in TYPES:
            raise ValueError(f"unknown input event '{kind}'")
        if self.record:
            self.events.append({"tick": self.tick, "type": kind, **data})
        c = self.cloth
        if kind == "grab":
            return c.grab(data["particle"], data.get("radius", 0.0))
        if kind == "drag":
            c.drag_to(data["target"])
        elif kind == "release":
            c.release(velocity=data.get("velocity"))
        elif kind == "cut":
            return c.cut(data["origin"], data["direction"], data["radius"])
        elif kind == "set":
            values = {k: tuple(v) if isinstance(v, list) else v for k, v in data["values"].items()}
            if rebuilds(values):
                self.load(dataclasses.replace(c.params, **values).validate())
            else:
                c.set_params(dataclasses.replace(c.params, **values).validate())
        elif kind == "reset":
            self.reset()
        elif kind == "scene":
            self.load(self.loader(data["name"]))
        elif kind == "camera":
            self.orbit = data["orbit"]
        return True

    def step(self):
        self.cloth.step()
        self.tick += 1

    # ------------------------------------------------------------ files
    def save(self, path):
        head = {"tearcloth_input": FORMAT, "scene": self.first_scene.name, "sets": self.sets,
                "seed": self.seed, "interactive": self.interactive, "frames": self.tick}
        with open(path, "w") as f:
            for row in [head] + self.events:
                f.write(json.dumps(row) + "\n")

    @staticmethod
    def read(path):
        """(header, events) of an input file; SceneError with one line if it is not one."""
        try:
            with open(path) as f:
                rows = [json.loads(line) for line in f if line.strip()]
        except OSError as e:
            raise SceneError(f"--replay {path}: cannot read it ({e.strerror})") from None
        except json.JSONDecodeError as e:
            raise SceneError(f"--replay {path}: not an input recording (line {e.lineno})") from None
        if not rows or rows[0].get("tearcloth_input") != FORMAT:
            raise SceneError(f"--replay {path}: not a tearcloth input recording")
        events = rows[1:]
        for e in events:
            if e.get("type") not in TYPES or not isinstance(e.get("tick"), int):
                raise SceneError(f"--replay {path}: bad event {json.dumps(e)[:60]}")
        return rows[0], events


class Replay:
    """Applies recorded events before the frames they were applied at."""

    def __init__(self, session, events):
        self.session, self.events, self.next = session, events, 0

    def before_frame(self):
        s = self.session
        while self.next < len(self.events) and self.events[self.next]["tick"] <= s.tick:
            e = dict(self.events[self.next])
            self.next += 1
            kind = e.pop("type")
            e.pop("tick")
            s.apply(kind, **e)
