"""Live plots drawn into the picture: a headless frame with --plots has its curves' pixels where
the curves belong (and the plot's corner has none of them without), the rest of the frame is
untouched; the window's canvas path draws the same curves into a GGUI frame."""
import dataclasses

import imageio.v2 as imageio
import numpy as np
import pytest

from conftest import skip_or_fail

import scenes
from cloth import Cloth
from helpers import small_tear
from ui import record, render
from ui.overlay import Overlay
from ui.plots import CURVES, FRAME, PANEL_BG, LivePlots

W, H = 320, 240


def tear():
    return dataclasses.replace(small_tear(), n=10).validate()


def run(tmp_path, name, plots):
    out = tmp_path / name
    ov = Overlay(plots=True) if plots else None
    code = record.record(record.ScriptDriver(Cloth(tear())),
                         lambda c: (lambda fr: (fr, render.SoftwareRenderer(fr, W, H)))(render.Frame(c)),
                         render.make_camera(tear()), 40, str(out), 60, overlay=ov,
                         log=open("/dev/null", "w"))
    assert code == 0
    return np.asarray(imageio.mimread(out))[..., :3].astype(int), ov


PALETTE = np.array([c for _, _, c, _ in CURVES] + [PANEL_BG, FRAME, render.BACKGROUND]) * 255


def near(img, rgb, tol=120):
    """Pixels whose nearest colour of the plots' palette is rgb: a GIF's palette moves thin
    lines' colours by up to about 60 (red comes back as (206, 63, 90))."""
    d = np.abs(img[..., None, :] - PALETTE).sum(-1)
    k = int(np.argmin(np.abs(PALETTE - np.array(rgb) * 255).sum(-1)))
    return (d.argmin(-1) == k) & (d[..., k] < tol)


def curve_hits(img, lp):
    """For each curve: the share of its points (20 along it) with a pixel of its colour
    within 2 px."""
    names = {col: name for _, name, col, _ in CURVES}
    out = {}
    for _, curves, _, _ in lp.panels():
        for pts, col, _ in curves:
            m = near(img, col)
            sample = pts[:: max(1, len(pts) // 20)]
            hit = [m[max(0, y - 2): y + 3, max(0, x - 2): x + 3].any()
                   for x, y in ((int(u * W), int((1 - v) * H)) for u, v in sample)]
            out[names[col]] = float(np.mean(hit))
    return out


def test_headless_frame_has_the_curves_where_they_belong(tmp_path):
    on, ov = run(tmp_path, "on.gif", True)
    off, _ = run(tmp_path, "off.gif", False)
    lp = ov.plots[0]
    last = on[-1]
    hits = curve_hits(last, lp)
    assert set(hits) == {"KE", "PE", "E", "max strain", "torn"}
    assert min(hits.values()) >= 0.9, hits
    # without plots, those places show the scene: at most a few points match by chance
    assert max(curve_hits(off[-1], lp).values()) <= 0.2
    # elsewhere the two videos are the same picture
    x0, y0, w, h = lp.box
    box = (slice(int((1 - y0 - h) * H), int((1 - y0) * H) + 1),
           slice(int(x0 * W), int((x0 + w) * W) + 1))
    outside = np.ones((H, W), bool)
    outside[box] = False
    diff = np.abs(on[-1] - off[-1]).sum(-1)
    assert diff[~outside].mean() > 20 * diff[outside].mean()   # (GIF palettes differ a little)


def test_plots_scroll_and_restart_after_a_reset():
    lp = LivePlots(seconds=1.0)
    row = dict(kinetic_energy=1.0, potential_energy=2.0, max_strain=0.1, torn=0)
    for k in range(200):
        lp.add(dict(row, t=k / 60, kinetic_energy=k))
    (rect, curves, labels, _), *_ = lp.panels()
    ke = curves[2][0]
    assert len(ke) == 61                              # the last second only
    assert ke[0, 0] == pytest.approx(rect[0] + 0.03 * rect[2])
    assert ke[-1, 0] == pytest.approx(rect[0] + 0.97 * rect[2])
    assert [lab[:2] for lab in labels] == [("E", 201.0), ("PE", 2.0), ("KE", 199.0)]
    lp.add(dict(row, t=0.0))                          # time went back: a reset
    assert len(lp.rows) == 1


def test_window_canvas_draws_the_same_curves(tmp_path):
    c = Cloth(tear())
    fr = render.Frame(c)
    try:
        r = render.GGUIRenderer(fr, W, H)
    except RuntimeError as e:
        skip_or_fail(f"no Vulkan for GGUI: {e}")
    lp = LivePlots()
    for _ in range(30):
        c.step()
        lp.add(record.stats_row(c))
    fr.update()
    r.draw(render.make_camera(c.scene))
    lp.draw_canvas(r.canvas, W, H)
    img = render._to_rgb8(r.window.get_image_buffer_as_numpy()).astype(int)
    hits = curve_hits(img, lp)
    assert min(hits.values()) >= 0.9, hits


def test_window_plots_do_not_grow_resident_memory():
    # with a uniform colour a draw, lavapipe recompiled (and kept) a shader for every curve:
    # 0.9 MB a frame; with per-vertex colours resident memory stays flat
    from tests.test_memory import rss_mb
    c = Cloth(tear())
    fr = render.Frame(c)
    try:
        r = render.GGUIRenderer(fr, 160, 120)
    except RuntimeError as e:
        skip_or_fail(f"no Vulkan for GGUI: {e}")
    cam, lp = render.make_camera(c.scene), LivePlots()
    for k in range(260):
        if k < 60:
            c.step()
            lp.add(record.stats_row(c))
        elif k == 60:
            before = rss_mb()
        fr.update()
        r.draw(cam)
        lp.draw_canvas(r.canvas, 160, 120)
        r.window.get_image_buffer_as_numpy()
    grown = rss_mb() - before
    assert grown < 15, f"resident memory grew by {grown:.1f} MB over 200 frames"
