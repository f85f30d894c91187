"""Long runs keep their memory: GGUI's meshes on the software Vulkan driver no longer leak a
shader variant a frame (ui/ggui_fix.py), so resident memory stays flat while frames go by."""
import numpy as np
import pytest

from conftest import skip_or_fail

import scenes
from cloth import Cloth
from helpers import small, small_tear
from ui import ggui_fix, render


def rss_mb():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    pytest.skip("no /proc/self/status")


def test_the_patched_shader_is_the_stock_one_without_its_branch():
    import os
    import taichi as ti
    stock = open(os.path.join(os.path.dirname(ti.__file__), "shaders", "Mesh_vk_vert.spv"), "rb").read()
    patched = ggui_fix._branch_free_mesh_vert(stock)
    assert patched is not None and patched != stock
    assert ggui_fix._branch_free_mesh_vert(patched) is None      # no branch left to rewrite
    assert ti.ui.Window is ggui_fix.LeakFreeWindow


def test_ggui_frames_do_not_grow_resident_memory():
    c = Cloth(small(small_tear(), n=16))
    fr = render.Frame(c)
    try:
        r = render.GGUIRenderer(fr, 160, 120)
    except RuntimeError as e:
        skip_or_fail(f"GGUI needs a Vulkan driver: {e}")
    cam = render.make_camera(c.scene)
    for _ in range(60):                  # warm up: pipelines, allocator pools
        fr.update()
        r.render(cam)
    before = rss_mb()
    for _ in range(300):                 # unpatched: about 0.3 MB a frame, 90 MB here
        fr.update()
        img = r.render(cam)
    grown = rss_mb() - before
    assert img.std() > 1                 # it drew something
    assert grown < 20, f"resident memory grew by {grown:.1f} MB over 300 frames"
