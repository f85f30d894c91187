"""Lessons: one short file each (a Lesson named LESSON), each showing one idea of the seed.
`python main.py --lesson NAME` runs one in the app or with --headless; --list-lessons lists
them in ORDER. docs/lessons.md is the guide; tests/test_lessons.py checks its numbers."""
import importlib
from dataclasses import dataclass

ORDER = ("euler_blowup", "super_elastic", "implicit_damping", "xpbd_stiffness",
         "break_vs_split", "stable_step")


@dataclass(frozen=True)
class Lesson:
    name: str
    title: str
    look_for: str           # one line, shown in the window and drawn into headless frames
    scene: str              # a scene of scenes/
    sets: tuple = ()        # KEY=VALUE for every copy (as --set)
    compare: tuple = ()     # one "KEY=VALUE[;KEY=VALUE]" a copy (as --compare); () = one cloth
    frames: int = 180       # headless, unless --frames says otherwise
    plots: bool = True      # live plots on


class LessonError(ValueError):
    """An unknown lesson; the message is one line."""


def load(name):
    if name not in ORDER:
        raise LessonError(f"unknown lesson '{name}'; known: {', '.join(ORDER)}")
    return importlib.import_module(f"lessons.{name}").LESSON


def all_lessons():
    return [load(name) for name in ORDER]
