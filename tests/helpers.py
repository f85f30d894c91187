"""Small builders shared by the tests."""
import dataclasses

import numpy as np
import taichi as ti

from cloth import Cloth, Scene
from cloth.grid import chain

QUIET = dict(gravity=0.0, drag=0.0, kd=0.0, strain_limit=0.0, ks_shear=0.0, ks_bend=0.0)


def spring(k=100.0, m=1.0, h=0.05, integrator="symplectic_euler", stretch=0.1, **kw):
    """One particle on a spring of rest length 1 to a pinned one: w = sqrt(k/m).
    With L = 1 the stiffness on strain ks equals k."""
    sc = Scene("spring", "one spring", **{**QUIET, "ks": k, "dt": h, "substeps": 1,
                                          "integrator": integrator, **kw}).validate()
    c = Cloth(sc, topology=chain(2, 1.0, m), real=ti.f64)
    c.x[1] = (0.0, -(1.0 + stretch), 0.0)
    return c


def particle(h=0.01, integrator="symplectic_euler", g=9.81):
    sc = Scene("fall", "free fall", **{**QUIET, "gravity": g, "dt": h, "substeps": 1,
                                       "integrator": integrator}).validate()
    return Cloth(sc, topology=chain(1, 1.0, 1.0, pinned_first=False), real=ti.f64)


def small(scene, **overrides):
    """A scene at a test size (overrides as keyword values)."""
    return dataclasses.replace(scene, **overrides).validate()


def energy_of_spring(c, k, m):
    x, v = c.positions().astype(np.float64), c.velocities().astype(np.float64)
    ext = np.linalg.norm(x[1] - x[0]) - 1.0
    return 0.5 * k * ext ** 2 + 0.5 * m * float(v[1] @ v[1])
