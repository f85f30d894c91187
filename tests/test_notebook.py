"""docs/lessons.ipynb runs top to bottom on the CPU (nbclient, a fresh kernel) and shows its
figures, its video and the numbers the lessons are about."""
import json
import os
import re

import nbformat
import pytest

from conftest import ROOT

nbclient = pytest.importorskip("nbclient")


def test_the_notebook_executes_and_shows_figures_and_a_video(tmp_path, monkeypatch):
    nb = nbformat.read(os.path.join(ROOT, "docs", "lessons.ipynb"), as_version=4)
    monkeypatch.setenv("TEARCLOTH_ROOT", ROOT)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outs if o.output_type == "error"]
    images = [o for o in outs if "image/png" in o.get("data", {})]
    assert len(images) >= 3                     # energy and strain, the histogram, the stats
    html = [o["data"]["text/html"] for o in outs if "text/html" in o.get("data", {})]
    assert any("<video" in h and "base64" in h for h in html)
    text = "".join(o.get("text", "") for o in outs if o.output_type == "stream")
    assert "exit code 0" in text
    # lesson 1: explicit Euler's copy blows up within a few frames (its rows are the frames
    # before it), symplectic Euler's runs all 40
    boom = re.search(r"copy 1 \(integrator=explicit_euler\): (\d+) frames blew up at frame (\d+): frozen", text)
    assert boom, text
    rows, frame = int(boom[1]), int(boom[2])
    assert 1 <= frame <= 10 and rows == frame, text
    assert "copy 2 (integrator=symplectic_euler): 40 frames ran to the end" in text
    # lesson 5: both copies tear; breaking springs keeps the particles, splitting adds some
    assert (tmp_path / "break_vs_split.mp4").stat().st_size > 10_000
    stats = [json.loads(x) for x in (tmp_path / "break_vs_split.jsonl").read_text().splitlines()]
    brk, split = ([r for r in stats if r["copy"] == k] for k in (0, 1))
    assert len(brk) == len(split) == 60
    assert brk[-1]["torn"] > 0 and brk[-1]["particles"] == brk[0]["particles"]
    assert split[-1]["torn"] > 0 and split[-1]["particles"] > split[0]["particles"]
