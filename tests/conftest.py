import os
import sys
import tempfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
if not os.environ.get("XDG_RUNTIME_DIR"):      # GGUI (Vulkan WSI) wants a private folder
    os.environ["XDG_RUNTIME_DIR"] = tempfile.mkdtemp(prefix="xdg-")

# bench.startup --cse's switch of Taichi's CSE pass: the tests run the levels as shipped
os.environ.pop("TEARCLOTH_TAICHI_CSE", None)
# the app's first frame in its own process, never in tests that do not ask for it (ui/background.py:
# "auto" decides by last time's compile, which would make a window test's path depend on the cache)
os.environ["TEARCLOTH_SECOND_PROCESS"] = "0"

import cloth  # noqa: E402,F401  (quiet taichi start-up)
from cloth.runtime import init  # noqa: E402

# Taichi's disk cache of compiled kernels: for the tests (and the app processes they start,
# through the environment) a folder of its own with room for all of them. At Taichi's default
# 100 MB it dropped the least recently used kernels each time the suite wrote it, so every
# run compiled most of them again (about 20 minutes on two cores).
os.environ.setdefault("TI_OFFLINE_CACHE_FILE_PATH", os.path.join(
    os.path.expanduser("~"), ".cache", "taichi", "ticache-tearcloth-tests"))
os.environ.setdefault("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", str(1 << 30))    # bytes (an i32)
init("cpu", log=open(os.devnull, "w"))

# In CI (.ci/run installs Vulkan, Xvfb and xdotool) a test that would skip for want of them fails:
# a broken install must not pass as a skip.
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def skip_or_fail(reason):
    """Skip a test that cannot run on this machine (no Vulkan driver, no Xvfb); fail in CI."""
    (pytest.fail if IN_CI else pytest.skip)(reason + (" (CI=true: a failure)" if IN_CI else ""))


@pytest.fixture(scope="module", autouse=True)
def fresh_taichi_program():
    """Each test file in a Taichi program of its own. Taichi's IR names a kernel's fields by
    id, and ids count up in a process, so a cloth's kernels compiled anew unless every cloth
    before it in the worker had been the same as in some earlier run (xdist deals the files out
    in another order each time): every cloth of the suite compiled its own (tear: 14 s).
    From a fresh program a file's cloths get the same ids in every run and every worker, and a
    scene's kernels come from Taichi's disk cache after the first file that used them."""
    import gc

    import taichi as ti
    gc.collect()                    # cloths the last file left free their fields while it lives
    ti.reset()
    init("cpu", log=open(os.devnull, "w"))
    yield


@pytest.fixture
def run_main():
    """Run `python main.py ARGS` in a subprocess; returns CompletedProcess (text)."""
    import subprocess

    def run(*args, timeout=300, env=None):
        e = dict(os.environ, **(env or {}))
        return subprocess.run([sys.executable, os.path.join(ROOT, "main.py"), *args],
                              capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=e)
    return run


# The costliest files first (the slowest tests of a cold run, --durations, on this project's
# 2-core machine): with --dist loadfile xdist deals the files out in collection order, and a
# heavy file dealt last kept one worker busy alone for the suite's last half hour.
HEAVY_FIRST = ("test_lanes.py", "test_selfcollision.py", "test_replay.py", "test_registry.py", "test_hard_cases.py",
               "test_app_tools.py", "test_tearing.py", "test_determinism.py", "test_lessons.py",
               "test_app.py", "test_golden.py", "test_stepping.py", "test_stability.py")


def pytest_collection_modifyitems(items):
    rank = {name: k for k, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda it: rank.get(os.path.basename(str(it.fspath)), len(rank)))  # stable
