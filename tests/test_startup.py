"""Start-up: what compiles is said on stderr (plain lines with a fixed prefix off a terminal),
SIGTERM ends a run as Ctrl-C does (exit code 143, the video playable, Taichi's cache written),
and --precompile files the kernels under the keys a later start looks for."""
import glob
import json
import os
import signal
import subprocess
import sys
import time

import imageio.v2 as imageio

from conftest import ROOT

MAIN = os.path.join(ROOT, "main.py")


def cached_kernels(folder):
    return sorted(glob.glob(os.path.join(folder, "**", "*.tic"), recursive=True))


def progress_lines(err):
    return [ln for ln in err.splitlines() if ln.startswith("tearcloth:")]


def test_sigterm_keeps_the_video_and_the_compiled_kernels(tmp_path):
    cache, out, stats = tmp_path / "cache", tmp_path / "t.mp4", tmp_path / "s.jsonl"
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    p = subprocess.Popen([sys.executable, MAIN, "--headless", "--scene", "hanging", "--frames",
                          "100000", "--out", str(out), "--width", "96", "--height", "64",
                          "--stats", str(stats)], stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)
    deadline = time.time() + 300
    while time.time() < deadline and (not stats.exists() or len(stats.read_text().splitlines()) < 5):
        time.sleep(0.2)
    assert not cached_kernels(cache)            # Taichi writes its cache only as the program ends
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 143, err
    assert "Traceback" not in err and "interrupted" in err
    n, rows = len(imageio.mimread(out)), len(stats.read_text().splitlines())
    assert n >= 5 and rows <= n <= rows + 1     # the signal may land between the two writes
    assert cached_kernels(cache)                # the next start loads them
    said = progress_lines(err)
    assert any("compiling the hanging scene (24 x 24" in ln for ln in said), err
    assert any(ln.startswith("tearcloth: ready: the hanging scene") for ln in said), err
    assert "\x1b" not in err                    # stderr is not a terminal: plain lines


def test_precompile_files_what_a_start_looks_for(tmp_path):
    cache = tmp_path / "cache"
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    r = subprocess.run([sys.executable, MAIN, "--precompile", "--scene", "hanging"], cwd=ROOT,
                       env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    said = progress_lines(r.stderr)
    assert said == [ln for ln in r.stderr.splitlines() if ln.strip()], r.stderr   # only progress
    assert said[0] == "tearcloth: precompile 1/2: the hanging scene for the app"
    assert any(ln.startswith("tearcloth: precompile 2/2: the hanging scene for --headless") for ln in said)
    assert said[-1].startswith("tearcloth: precompiled 2 of 2 in ") and str(cache) in said[-1]
    estimates = json.load(open(cache / "tearcloth-compile-times.json"))
    cloths = [k for k in estimates if not k.startswith("the app: ")]
    assert sorted(k.split("|")[5] for k in cloths) == ["False", "True"]   # the app, headless
    # and the app's start as compiled, so that the next one runs in one process (ui/background.py)
    assert [v.get("cold") for k, v in estimates.items() if k.startswith("the app: ")] == [True]
    filed = cached_kernels(cache)
    assert filed
    # a headless start and the app's (its hidden window) find every kernel in the cache: they
    # file nothing new, and say how long the same compile took before
    for args in (["--headless", "--scene", "hanging", "--frames", "2", "--out", str(tmp_path / "h.mp4")],
                 ["--scene", "hanging", "--precompile-app"]):
        again = subprocess.run([sys.executable, MAIN, *args], cwd=ROOT, env=env,
                               capture_output=True, text=True, timeout=300)
        assert again.returncode == 0, again.stderr
        assert "last time" in again.stderr and "first time" not in again.stderr, again.stderr
        assert cached_kernels(cache) == filed, args


def test_precompile_goes_alone(run_main):
    r = run_main("--precompile", "--headless", "--out", "x.mp4")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "--precompile" in r.stderr and "Traceback" not in r.stderr


def test_the_startup_bench_refuses_an_unknown_scene_in_one_line():
    bad = subprocess.run([sys.executable, "-m", "bench.startup", "--cse", "--scene", "nope"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown scene 'nope'" in bad.stderr
    assert bad.stderr.count("\n") == 1, bad.stderr


def test_the_quick_wrapper_gives_taichis_debug_text_unchanged():
    # runtime.QuickWrapper stands in for TextWrapper in Taichi's AST builder: for every line of
    # this project's source, and caret lines under it as the builder makes them, the same lines
    import random
    import textwrap

    from cloth.runtime import QuickWrapper
    quick, slow = QuickWrapper(width=80), textwrap.TextWrapper(width=80)
    lines = []
    for path in glob.glob(os.path.join(ROOT, "**", "*.py"), recursive=True):
        lines += open(path, encoding="utf-8").read().split("\n")
    rnd = random.Random(0)
    hints = []
    for line in lines:
        a = rnd.randrange(len(line) + 1)
        b = rnd.randrange(a, len(line) + 1)
        hints.append((" " * a + "^" * (b - a)).ljust(len(line)))
    odd = ["", "   ", "x" * 80, "x" * 80 + "  ", "x" * 81, "\tx = 1", "a\x0cb", "é = 1", "x " * 41]
    cases = lines + hints + odd
    assert len(lines) > 10000
    assert [quick.wrap(c) for c in cases] == [slow.wrap(c) for c in cases]


KEY_CHILD = """
import sys, textwrap
import cloth
from cloth.runtime import init, QuickWrapper
init("cpu")
from taichi.lang.ast import ast_transformer_utils as u
assert u.TextWrapper is QuickWrapper
if sys.argv[1] == "off":
    u.TextWrapper = textwrap.TextWrapper
import scenes
from cloth import Cloth
Cloth(scenes.load("hanging").with_overrides(["n=6"])).step()
"""


def test_the_quick_wrapper_leaves_the_cache_keys_alone(tmp_path):
    # init installs the quick wrapper (the child asserts it), and a start with it finds every
    # kernel a start with Taichi's own TextWrapper filed (it writes no new file): Taichi does
    # not hash the debug text (a planted change of the text left the keys as they were), so
    # a cache from before the wrapper still serves
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(tmp_path / "cache"), PYTHONPATH=ROOT)
    found = []
    for mode in ("off", "on"):
        r = subprocess.run([sys.executable, "-c", KEY_CHILD, mode], env=env, cwd=ROOT,
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        found.append(cached_kernels(tmp_path / "cache"))
    assert len(found[0]) > 10
    assert found[1] == found[0]
