"""docs/lessons.ipynb runs top to bottom on the CPU (nbclient, a fresh kernel) and shows its
figures and its video."""
import os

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
    assert "exit code 0" in text and "blew up at frame" in text
    assert (tmp_path / "break_vs_split.mp4").stat().st_size > 10_000
