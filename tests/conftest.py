import os
import sys
import tempfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
if not os.environ.get("XDG_RUNTIME_DIR"):      # GGUI (Vulkan WSI) wants a private folder
    os.environ["XDG_RUNTIME_DIR"] = tempfile.mkdtemp(prefix="xdg-")

import cloth  # noqa: E402,F401  (quiet taichi start-up)
from cloth.runtime import init  # noqa: E402

init("cpu", log=open(os.devnull, "w"))


@pytest.fixture
def run_main():
    """Run `python main.py ARGS` in a subprocess; returns CompletedProcess (text)."""
    import subprocess

    def run(*args, timeout=300, env=None):
        e = dict(os.environ, **(env or {}))
        return subprocess.run([sys.executable, os.path.join(ROOT, "main.py"), *args],
                              capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=e)
    return run
