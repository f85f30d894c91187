"""Bit-identical runs: no float atomics in a step, reductions in a fixed order, tear
candidates sorted before use. So a run repeats itself exactly: torn, under every solver, with
parallel loops as with serial ones, and in another process."""
import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

import scenes
from cloth import Cloth, model, solvers
from cloth.script import DragScript
from conftest import ROOT
from helpers import small, small_tear


def rip(**kw):
    """The tear scene at 16 x 16 through its scripted rip (90 frames): (positions,
    triangles, breaks)."""
    sc = small(small_tear(), n=16, **kw)
    c = Cloth(sc)
    script = DragScript(c, sc.drags)
    for _ in range(90):
        script.before_frame()
        c.step()
    tri = c.tri.to_numpy()[: 3 * c.triangle_count]
    return c.positions().copy(), tri, c.tearing.breaks


def digest(run):
    x, tri, breaks = run
    return hashlib.sha256(x.tobytes() + tri.tobytes() + str(breaks).encode()).hexdigest()


def test_a_torn_run_repeats_bit_for_bit():
    a, b = rip(), rip()
    assert a[2] > 10                                   # it tore
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]


@pytest.mark.parametrize("integrator", solvers.NAMES)
def test_every_solver_repeats_bit_for_bit(integrator):
    sc = small(scenes.load("hanging"), n=12, integrator=integrator)
    runs = []
    for _ in range(2):
        c = Cloth(sc)
        for _ in range(10):
            c.step()
        runs.append((c.positions().copy(), c.velocities().copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


@pytest.fixture
def all_parallel(monkeypatch):
    """Every loop parallel, whatever the cloth's size (on two threads here)."""
    for name in ("PARALLEL_MIN_HEAVY", "PARALLEL_MIN_LIGHT", "PARALLEL_MIN_LANES"):
        monkeypatch.setattr(model, name, 0)


def test_parallel_loops_repeat_a_torn_run_bit_for_bit(all_parallel):
    # two threads share every loop: the answer must not depend on which thread did what
    c = Cloth(small(small_tear(), n=16))
    assert not (c.model.loops.heavy or c.model.loops.light or c.model.loops.colours)
    a, b = rip(), rip()
    assert a[2] > 10
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]


@pytest.mark.parametrize("integrator", solvers.NAMES)
def test_parallel_loops_repeat_each_solver_bit_for_bit(all_parallel, integrator):
    sc = small(scenes.load("hanging"), n=12, integrator=integrator)
    runs = []
    for _ in range(2):
        c = Cloth(sc)
        for _ in range(10):
            c.step()
        runs.append(c.positions().copy())
    assert not c.model.loops.heavy
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("integrator,provot", [("symplectic_euler", 0.0), ("symplectic_euler", 0.1),
                                               ("implicit_euler", 0.1), ("bdf2", 0.1), ("xpbd", 0.1)])
def test_parallel_and_serial_loops_agree_to_rounding(all_parallel, integrator, provot):
    # the same functions compiled into a parallel task or a serial loop: LLVM may contract
    # multiply-adds differently, so the two agree to rounding (float64 here), not bit for bit
    import taichi as ti
    sc = small(scenes.load("hanging"), n=12, integrator=integrator, strain_limit=provot)
    runs = []
    for threshold in (0, 10 ** 9):
        for name in ("PARALLEL_MIN_HEAVY", "PARALLEL_MIN_LIGHT", "PARALLEL_MIN_LANES"):
            setattr(model, name, threshold)
        c = Cloth(sc, real=ti.f64)
        for _ in range(10):
            c.step()
        runs.append(c)
    par, ser = runs
    assert par.path() == ser.path().replace(" serial", "")
    assert np.abs(par.positions() - ser.positions()).max() < 1e-12


def test_parallel_and_serial_lanes_agree_through_the_first_tear(all_parallel):
    # the lanes' parallel and serial loops through the rip (float64): the same torn count every
    # frame up to the first tear event and five frames past it, the same springs broken
    import taichi as ti
    sc = small(small_tear(), n=16)
    runs = []
    for threshold in (0, 10 ** 9):
        for name in ("PARALLEL_MIN_HEAVY", "PARALLEL_MIN_LIGHT", "PARALLEL_MIN_LANES"):
            setattr(model, name, threshold)
        c = Cloth(sc, real=ti.f64)
        script = DragScript(c, sc.drags)
        torn, first = [], None
        for f in range(90):
            script.before_frame()
            c.step()
            torn.append(c.stats()["torn"])
            if first is None and torn[-1]:
                first = f
            if first is not None and f == first + 5:
                break
        runs.append((c, torn, c.model.spring_alive.to_numpy().copy(), c.positions().copy()))
    (par, tp, ap, xp), (ser, ts, as_, xs) = runs
    assert "lanes" in ser.path() and " serial" in ser.path() and " serial" not in par.path()
    assert tp == ts and tp[-1] > 0, (tp, ts)
    assert np.array_equal(ap, as_)                      # the same springs broken
    assert np.abs(xp - xs).max() < 1e-9


def test_another_process_gives_the_same_torn_run():
    code = ("import sys; sys.path[:0] = ['tests', '.']; import conftest, test_determinism as t; "
            "print(t.digest(t.rip()))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=300, env=dict(os.environ))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-1] == digest(rip())
