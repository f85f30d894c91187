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
    assert np.abs(a.astype(float) - b.astype(float)).mean() < 12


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
