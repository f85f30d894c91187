"""Figures with matplotlib: --plot from any --stats file (JSON lines or CSV), copies on one axis,
the strain histogram, the study's work-precision plot in the registry's colours, bad input."""
import json

import numpy as np
import pytest
from PIL import Image

import scenes
from bench import plot as wp
from cloth import Cloth, solvers
from tests.helpers import small, small_tear
from ui import figures
from ui.stats import open_stats


@pytest.fixture(scope="module")
def rows():
    c = Cloth(small(scenes.load("hanging"), n=8, substeps=8, dt=1 / 480))
    out = []
    for _ in range(12):
        c.step()
        out.append(c.stats())
    return out


def write(path, rows, **extra):
    s = open_stats(str(path))
    for r in rows:
        s.write(dict(r, **extra))
    s.close()
    return str(path)


def test_plot_from_json_lines_and_csv_draws_the_stats(tmp_path, rows):
    for name in ("run.jsonl", "run.csv"):
        path = write(tmp_path / name, rows)
        fig = figures.stats_figure([path])
        energy, strain, torn = fig.axes
        ke = [ln for ln in energy.lines if ln.get_label() == "kinetic"][0]
        total = [ln for ln in energy.lines if ln.get_label() == "total"][0]
        np.testing.assert_allclose(ke.get_xdata(), [r["t"] for r in rows])
        np.testing.assert_allclose(ke.get_ydata(), [r["kinetic_energy"] for r in rows])
        np.testing.assert_allclose(total.get_ydata(),
                                   [r["kinetic_energy"] + r["potential_energy"] for r in rows])
        np.testing.assert_allclose(strain.lines[0].get_ydata(), [r["max_strain"] for r in rows])
        assert torn.lines[0].get_ydata().max() == 0      # nothing tears on hanging


def test_copies_and_files_share_an_axis_each_labelled(tmp_path, rows):
    a = write(tmp_path / "a.jsonl", rows[:6], copy=0, copy_label="ks=30")
    with open(a, "a") as f:
        for r in rows[:6]:
            f.write(json.dumps(dict(r, copy=1, copy_label="ks=60", integrator="xpbd")) + "\n")
    fig = figures.stats_figure([a])
    strain = fig.axes[1]
    assert [ln.get_label() for ln in strain.lines] == ["ks=30", "ks=60"]
    # a row that names its integrator takes the registry's colour
    assert strain.lines[1].get_color() == pytest.approx(
        tuple(c / 255 for c in solvers.info("xpbd").colour))
    b = write(tmp_path / "b.jsonl", rows, integrator="xpbd")
    lines = figures.stats_figure([a, b]).axes[1].lines
    assert [ln.get_label() for ln in lines] == ["a: ks=30", "a: ks=60", "b"]
    # two series of one integrator: the registry cannot tell them apart, the cycle does
    assert len({ln.get_color() for ln in lines}) == 3


def test_png_and_svg_are_written(tmp_path, rows, run_main):
    path = write(tmp_path / "run.jsonl", rows)
    png, svg = tmp_path / "fig.png", tmp_path / "fig.svg"
    r = run_main("--plot", path, path, "--out", str(png))
    assert r.returncode == 0, r.stderr
    im = np.asarray(Image.open(png).convert("RGB"))
    assert im.shape == (700, 700, 3)
    assert (im.sum(2) < 600).mean() > 0.01          # axes, curves and text on white
    figures.plot_stats([path], str(svg))
    text = svg.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text and text.count("<path") > 10


@pytest.mark.parametrize("args,says", [
    (["--plot", "nothere.jsonl", "--out", "f.png"], "no such stats file"),
    (["--plot", "README.md", "--out", "f.png"], "is not JSON"),
    (["--plot", "pytest.ini"], "needs --out"),
    (["--plot", "README.md", "--out", "f.gif"], "must end in .png or .svg"),
])
def test_bad_plot_input_is_one_line_and_exit_2(run_main, args, says):
    r = run_main(*args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and says in r.stderr


def test_a_stats_file_without_its_keys_is_refused(tmp_path):
    p = tmp_path / "x.jsonl"
    p.write_text('{"frame": 1}\n')
    with pytest.raises(figures.FigureError, match="not a --stats file"):
        figures.read_stats(str(p))


def test_strain_histogram_counts_every_in_plane_spring():
    c = Cloth(small(small_tear(), n=8, substeps=8, dt=1 / 480))
    c.step()
    fig = figures.strain_histogram(c)
    ax = fig.axes[0]
    counts = [p.get_height() for p in ax.patches]
    a, b, L, fam, alive = c.springs()
    assert sum(counts) == int((alive & (fam != 2)).sum())
    assert {ln.get_label() for ln in ax.lines} == {"Provot 0.1", "tear 0.3"}


def test_work_precision_plot_uses_the_registry_colours(tmp_path):
    rows = []
    for name in ("symplectic_euler", "implicit_euler+provot"):
        for k, ms in enumerate((1.0, 2.0, 4.0)):
            rows.append(dict(scene="spring", integrator=name, ms_per_frame=ms,
                             error=1e-2 / 2 ** k, stable=True))
    rows.append(dict(scene="spring", integrator="explicit_euler", ms_per_frame=1.0, error=None,
                     stable=False))
    out = tmp_path / "wp.png"
    wp.work_precision({"rows": rows}, str(out), "test machine")
    im = np.asarray(Image.open(out).convert("RGB")).astype(int)
    for name in ("symplectic_euler", "implicit_euler+provot", "explicit_euler"):
        col = np.array(wp.COLOURS[name])
        assert (np.abs(im - col).sum(2) < 30).sum() > 20, name     # its curve or its crosses
