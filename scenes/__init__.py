"""One small file a scene; each defines SCENE. ORDER fixes the list (and keys 1-9 in the app)."""
import importlib

ORDER = ("tear", "hanging", "drape", "flag", "rip", "fold", "flap", "fray")


def load(name):
    if name not in ORDER:
        from cloth import SceneError
        raise SceneError(f"unknown scene '{name}'; known: {', '.join(ORDER)}")
    return importlib.import_module(f"scenes.{name}").SCENE.validate()


def all_scenes():
    return [load(name) for name in ORDER]
