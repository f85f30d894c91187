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


def test_the_colour_only_fragment_shader_keeps_the_stock_declarations_and_writes_the_colour(tmp_path):
    """ui/ggui_fix.py's Mesh fragment shader: valid SPIR-V (spirv-val), the stock shader's
    bindings and inputs kept (GGUI checks its pipeline layout against them), and a main that
    only copies the colour at location 3 to the output; another shader is left alone."""
    import os
    import shutil
    import struct
    import subprocess
    import taichi as ti
    folder = os.path.join(os.path.dirname(ti.__file__), "shaders")
    stock = open(os.path.join(folder, "Mesh_vk_frag.spv"), "rb").read()
    patched = ggui_fix._color_only_mesh_frag(stock)
    assert patched is not None and len(patched) < len(stock)
    assert ggui_fix._color_only_mesh_frag(open(os.path.join(folder, "Lines_vk_frag.spv"), "rb").read()) is None

    def ops(spv):
        w = struct.unpack(f"<{len(spv) // 4}I", spv)
        out, i = [], 5
        while i < len(w):
            out.append((w[i] & 0xFFFF, w[i + 1:i + (w[i] >> 16)]))
            i += w[i] >> 16
        return out
    bindings = lambda spv: sorted(a for op, a in ops(spv) if op == 71 and a[1] in (30, 33))  # noqa: E731
    assert bindings(patched) == bindings(stock)             # Location and Binding decorations
    body = [op for op, _ in ops(patched)]
    body = body[body.index(54):]                            # OpFunction ..
    assert body == [54, 248, 61, 62, 253, 56]               # label, load, store, return, end
    assert ggui_fix.ggui_package_path() is not None
    assert open(os.path.join(ggui_fix.ggui_package_path(), "shaders", "Mesh_vk_frag.spv"), "rb").read() == patched
    if not shutil.which("spirv-val"):
        skip_or_fail("needs spirv-val (apt-get install spirv-tools) to validate the shader")
    (tmp_path / "frag.spv").write_bytes(patched)
    r = subprocess.run(["spirv-val", "--target-env", "vulkan1.0", str(tmp_path / "frag.spv")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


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
