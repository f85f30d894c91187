"""Pictures and video: both renderers draw the cloth where it is, agree with each other, and
recordings decode to the frames asked for."""
import json
import os

import imageio.v2 as imageio
import numpy as np
import pytest

from conftest import skip_or_fail

import scenes
from cloth import Cloth
from cloth.script import DragScript
from helpers import small_tear
from ui import render

BG = np.array(render.BACKGROUND) * 255


def cloth_mask(img):
    return np.abs(img.astype(float) - BG).sum(-1) > 30


def ggui_or_skip(frame, w, h):
    try:
        return render.GGUIRenderer(frame, w, h)
    except RuntimeError as e:
        skip_or_fail(f"GGUI needs a Vulkan driver (mesa-vulkan-drivers): {e}")


@pytest.fixture(scope="module")
def swung():
    sc = scenes.load("hanging")
    c = Cloth(sc)
    for _ in range(20):
        c.step()
    fr = render.Frame(c)
    fr.update()
    return sc, c, fr


def test_software_frame_shows_the_cloth(swung, tmp_path):
    sc, c, fr = swung
    img = render.SoftwareRenderer(fr, 160, 120).render(render.make_camera(sc))
    imageio.imwrite(tmp_path / "software.png", img)
    share = cloth_mask(img).mean()
    assert img.shape == (120, 160, 3) and 0.03 < share < 0.6
    # the pins (top corners, dark) are above the bottom of the cloth on screen
    rows = np.nonzero(cloth_mask(img).any(1))[0]
    assert rows.max() - rows.min() > 20


def test_ggui_and_software_draw_the_same_picture(swung):
    sc, c, fr = swung
    g = ggui_or_skip(fr, 160, 120)
    cam = render.make_camera(sc)
    a, b = g.render(cam), render.SoftwareRenderer(fr, 160, 120).render(cam)
    ma, mb = cloth_mask(a), cloth_mask(b)
    iou = (ma & mb).sum() / (ma | mb).sum()
    assert 0.03 < ma.mean() < 0.6
    assert iou > 0.85, f"coverage overlap {iou:.2f}"
    # where both draw the cloth they interpolate the same lit vertex colours: apart only where
    # a triangle's edge falls on a pixel centre differently (lit per pixel, the whole picture
    # was allowed a mean of 12)
    d = np.abs(a.astype(int) - b.astype(int)).max(-1)[ma & mb]
    assert d.mean() < 1.0 and np.percentile(d, 99) <= 2, (d.mean(), np.percentile(d, 99))


def test_the_vertex_lighting_draws_the_per_pixel_picture():
    """The renderers light the vertices and interpolate the colour (Frame.light_vertices; lit at
    every pixel, GGUI's shader cost lavapipe 38 ms a window filled). Against the same picture
    lit at every pixel (the software renderer's reference): apart where a checker edge or a
    fold crosses a triangle, under a level on average. (Measured at 320 x 240: mean 0.17,
    99th percentile 3 levels of 255.)"""
    c = Cloth(small_tear())
    script = DragScript(c, c.scene.drags)
    for _ in range(30):                 # pulled: folds and a tear
        script.before_frame()
        c.step()
    fr = render.Frame(c)
    fr.update()
    cam = render.make_camera(c.scene)
    a = render.SoftwareRenderer(fr, 320, 240).render(cam)
    b = render.SoftwareRenderer(fr, 320, 240, per_pixel=True).render(cam)
    unlit = fr.lit.to_numpy()
    fr.lit.copy_from(fr.col)            # (the albedo alone: what the comparison tells apart)
    flat = render.SoftwareRenderer(fr, 320, 240).render(cam)
    fr.lit.from_numpy(unlit)
    d = np.abs(a.astype(int) - b.astype(int)).max(-1)
    assert cloth_mask(a).mean() > 0.05
    assert d.mean() < 1.0 and np.percentile(d, 99) <= 4, (d.mean(), np.percentile(d, 99))
    print(f"vertex against pixel lighting: mean {d.mean():.3f}, 99th percentile {np.percentile(d, 99)}")
    assert np.abs(flat.astype(int) - b.astype(int)).max(-1)[cloth_mask(b)].mean() > 10


STILL_PICTURE = """
import sys
import numpy as np
import taichi as ti
from cloth.runtime import init
init("cpu")
import scenes
from ui import geometry, render

sc = scenes.load("drape")
pos, nrm, col, tri = geometry.static_meshes(sc)


@ti.data_oriented
class Still(render.LitVertices):
    def __init__(self):
        self.make_vertices(len(pos))
        self.pos.from_numpy(pos)
        self.nrm.from_numpy(nrm)
        self.col.from_numpy(col)
        self.idx = ti.field(ti.i32, tri.size)
        self.idx.from_numpy(tri.ravel())
        self.light_at, self.drawn_vertices, self.triangle_count = render.light_position(sc), len(pos), len(tri)


fr = Still()
fr.light()
np.save(sys.argv[1], render.GGUIRenderer(fr, 160, 120).render(render.make_camera(sc)))
print(ti.ui.Window.__name__)
"""


def test_the_colour_only_fragment_shader_draws_what_the_stock_shader_draws(tmp_path):
    """ui/ggui_fix.py's Mesh fragment shader writes the vertex colour; Taichi's stock one, with
    no point light and a white ambient (as GGUIRenderer draws), computes the same colour: the
    ground and the ball of `drape`, each drawn by both, are the same bits."""
    import subprocess
    import sys
    from conftest import ROOT
    got = {}
    for stock in (False, True):
        env = dict(os.environ, TEARCLOTH_STOCK_GGUI="1") if stock else \
            {k: v for k, v in os.environ.items() if k != "TEARCLOTH_STOCK_GGUI"}
        out = tmp_path / f"{stock}.npy"
        r = subprocess.run([sys.executable, "-c", STILL_PICTURE, str(out)], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=300)
        if r.returncode != 0 and "Vulkan" in r.stderr:
            skip_or_fail(f"GGUI needs a Vulkan driver: {r.stderr.strip().splitlines()[-1]}")
        assert r.returncode == 0, r.stderr
        assert r.stdout.split()[-1] == ("Window" if stock else "LeakFreeWindow")
        got[stock] = np.load(out)
    assert cloth_mask(got[False]).mean() > 0.3          # the ground and the ball
    assert np.array_equal(got[False], got[True])


def test_camera_moves_the_picture(swung):
    sc, c, fr = swung
    r = render.SoftwareRenderer(fr, 160, 120)
    a = r.render(render.make_camera(sc))
    import dataclasses
    moved = dataclasses.replace(sc, camera=((2.5, 0.9, 0.5), sc.camera[1]))
    b = r.render(render.make_camera(moved))
    assert (cloth_mask(a) ^ cloth_mask(b)).mean() > 0.02


def test_strain_colours_go_from_blue_at_rest_to_red_when_pulled():
    from helpers import small
    sc = small(scenes.load("tear"), tear_strain=0.0, gravity=0.0)   # stretch without tearing
    c = Cloth(sc)
    fr = render.Frame(c)
    fr.update(strain_colors=True)
    red = lambda: c.render_color.to_numpy()[:, 0] - c.render_color.to_numpy()[:, 2]  # noqa: E731
    assert red().max() < -0.5                        # unstretched: all blue
    script = DragScript(c, sc.drags)
    for _ in range(70):
        script.before_frame()
        c.step()
    fr.update(strain_colors=True)
    assert (red() > 0).mean() > 0.2                  # the pulled sheet turns red
    fr.update(strain_colors=False)
    assert np.allclose(c.render_color.to_numpy(), c.base_color.to_numpy())


@pytest.mark.parametrize("ext", ["mp4", "gif"])
def test_recording_decodes_to_exactly_n_changing_frames(run_main, tmp_path, ext):
    out = tmp_path / f"hanging.{ext}"
    stats = tmp_path / "stats.jsonl"
    r = run_main("--headless", "--scene", "hanging", "--frames", "12", "--out", str(out),
                 "--width", "160", "--height", "120", "--stats", str(stats))
    assert r.returncode == 0, r.stderr
    frames = imageio.mimread(out, memtest=False)
    assert len(frames) == 12
    assert frames[0].shape[:2] == (120, 160)
    assert np.abs(frames[0].astype(float) - frames[-1].astype(float)).mean() > 1.0
    rows = [json.loads(line) for line in stats.read_text().splitlines()]
    assert len(rows) == 12 and rows[-1]["frame"] == 11
    need = {"frame", "t", "particles", "springs", "torn", "max_strain", "mean_strain",
            "kinetic_energy", "potential_energy", "penetration", "finite", "sim_ms", "render_ms"}
    assert need <= set(rows[0]) and all(r["finite"] for r in rows)


def test_without_vulkan_the_software_renderer_records(run_main, tmp_path):
    out = tmp_path / "drape.mp4"
    r = run_main("--headless", "--scene", "drape", "--set", "n=32", "--set", "mass=1024",
                 "--frames", "6", "--out", str(out), "--width", "160", "--height", "120",
                 env={"VK_ICD_FILENAMES": "/nonexistent.json",
                      "VK_DRIVER_FILES": "/nonexistent.json"})
    assert r.returncode == 0, r.stderr
    assert "renderer: software" in r.stderr
    assert len(imageio.mimread(out)) == 6
    assert os.path.getsize(out) > 0
