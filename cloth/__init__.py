"""Tearcloth simulation core: no window code here."""
import os

# Quiet start: no banner on import, no network version check (set before taichi loads).
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")

from .scene import Box, Drag, Scene, SceneError, Sphere  # noqa: E402,F401
from .sim import Cloth, Unstable  # noqa: E402,F401
