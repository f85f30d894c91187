"""The benchmarks' measuring (not their timings): our drape against Taichi's own example."""
import io

import pytest

import scenes
from bench.scene import compare_with_example


def test_drape_gives_taichi_examples_answer():
    # same cloth, springs, substeps and ball: after 0.5 s the mean height and the spread agree
    # to the schemes' difference (README: within 7 mm and 2 mm)
    res = compare_with_example(scenes.load("drape"), frames=3, seed=0, out=io.StringIO())
    if res is None:
        pytest.skip("Taichi's example could not be loaded from this wheel")
    assert res["n"] == 128 and res["substeps"] == 53
    assert res["ours_mean_height_0p5s"] == pytest.approx(res["mean_height_0p5s"], abs=0.01)
    assert res["ours_spread_0p5s"] == pytest.approx(res["spread_0p5s"], abs=0.003)
    assert res["ms_per_frame"] > 0 and res["ours_ms_per_frame"] > 0
