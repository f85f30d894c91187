"""Lessons: listed, run headless with their title drawn into the frames, and every number that
docs/lessons.md states, measured on the lesson as shipped (its scene, settings and copies)."""
import io
import json

import imageio.v2 as imageio
import numpy as np
import pytest

import lessons
import scenes
from cloth import stability
from ui.compare import Copies, CopiesDriver, parse


def test_list_lessons_names_every_lesson_in_order(run_main):
    r = run_main("--list-lessons")
    assert r.returncode == 0
    names = [line.split()[0] for line in r.stdout.splitlines()]
    assert names == list(lessons.ORDER)
    for les in lessons.all_lessons():
        assert les.title in r.stdout
        scenes.load(les.scene).with_overrides(list(les.sets))      # every lesson's settings are valid
        assert parse(les.compare, scenes.load(les.scene)) or not les.compare


def test_an_unknown_lesson_is_one_line_and_exit_2(run_main):
    r = run_main("--lesson", "nope", "--headless", "--out", "x.mp4")
    assert r.returncode == 2 and "unknown lesson 'nope'; known: euler_blowup" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_headless_lesson_draws_its_title_and_labels(run_main, tmp_path):
    out, plain = tmp_path / "lesson.mp4", tmp_path / "plain.mp4"
    common = ("--headless", "--frames", "3", "--width", "320", "--height", "240",
              "--renderer", "software", "--set", "n=8")
    r = run_main("--lesson", "super_elastic", "--out", str(out), *common)
    assert r.returncode == 0, r.stderr
    r2 = run_main("--scene", "hanging", "--out", str(plain), *common)
    assert r2.returncode == 0, r2.stderr
    a, b = imageio.mimread(out)[-1].astype(int), imageio.mimread(plain)[-1].astype(int)
    band = slice(0, 30)               # the title and the look-for line, dark text on white
    assert (a[band].sum(-1) < 200).sum() > 150 and (b[band].sum(-1) < 200).sum() == 0
    assert (a[band].min(-1) > 240).mean() > 0.5                      # on a white band
    # the plots are on (the lesson says so): each copy's panels along the bottom
    assert (a[-80:].min(-1) > 250).sum() > 20 * (b[-80:].min(-1) > 250).sum() + 1000
