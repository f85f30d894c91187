"""The speed-versus-error study (python main.py --bench [--quick] [--json FILE]).

For each scene, integrator (with and without Provot's limit) and a sweep of substep sizes
h = 1/(60 k) from beyond the stability edge down, it runs 0.5 s of simulated time in float32
and records: median ms per frame (1/60 s), the RMS particle position error against a
reference at fixed times divided by the cloth's size, max and 99th-percentile strain, energy
drift, and whether it stayed stable.

The reference is the same discrete model in float64, symplectic Euler, with a step at most
1/32 of the predicted stability limit and 1/32 of the sweep's smallest step; it checks itself
against a run at twice its step (the change must be under a tenth of the smallest error
reported). For the single spring
the reference is the closed form x(t) = A cos(w t).
"""
import contextlib
import dataclasses
import json
import math
import statistics
import sys
import time

import numpy as np
import taichi as ti

from cloth import Cloth, Scene, Unstable, grid, stability
from cloth.grid import chain
from cloth.scene import INTEGRATORS
from cloth.sim import reuse

from .common import machine

TIMES = (0.25, 0.5)                 # seconds at which errors are measured
FRAME = 1.0 / 60


def spring_scene():
    # one particle of 0.1 kg on a spring of 1 m, k = 40 N/m (w = 20 rad/s), no gravity
    return Scene("spring", "one spring, closed form", n=2, size=1.0, mass=0.2, ks=40.0,
                 ks_shear=0.0, ks_bend=0.0, kd=0.0, drag=0.0, gravity=0.0,
                 strain_limit=0.0).validate()


_pool = None           # {(scene at a fixed step, precision): Cloth} inside pooled()


@contextlib.contextmanager
def pooled():
    """Inside it, build() keeps one cloth per scene, precision, integrator and limit and
    hands it back reset at the run's step (cloth.sim.reuse), so a sweep of steps compiles its
    kernels once, not once a step. The pool ends with the block (its Taichi program's)."""
    global _pool
    outer = _pool
    _pool = {} if outer is None else outer
    try:
        yield
    finally:
        _pool = outer


def build(sc, real, integrator, k, provot):
    s = dataclasses.replace(sc, integrator=integrator, dt=FRAME / k, substeps=k,
                            strain_limit=sc.strain_limit if provot else 0.0).validate()
    spring = sc.name in ("spring", "damped_spring")
    c = reuse(_pool, s, lambda: Cloth(s, topology=chain(2, 1.0, 0.1) if spring else None,
                                      real=real), real)
    if spring:
        c.x[1] = (0.0, -1.1, 0.0)
    return c


def damped_spring_scene():
    # the spring with a damper: kd = 0.4 N s/m on 0.1 kg (g = 4/s, w = 20 rad/s, a tenth of
    # critical), for the orders of the solvers that treat damping on its own (BDF2, Bridson)
    return dataclasses.replace(spring_scene(), name="damped_spring", kd=0.4).validate()


def exact_damped_spring(t, g=4.0, w=20.0, e0=0.1):
    """x'' = -w^2 x - g x' from rest at e0: e0 e^(-g t/2) (cos wd t + g/(2 wd) sin wd t)."""
    wd = math.sqrt(w * w - g * g / 4)
    e = e0 * math.exp(-g * t / 2) * (math.cos(wd * t) + g / (2 * wd) * math.sin(wd * t))
    return np.array([[0.0, 0.0, 0.0], [0.0, -(1.0 + e), 0.0]])


def exact_spring(t):
    w = math.sqrt(40.0 / 0.1)
    return np.array([[0.0, 0.0, 0.0], [0.0, -(1.0 + 0.1 * math.cos(w * t)), 0.0]])


def run(sc, integrator, k, provot, real=ti.f32, frames=30, timed=True, times=TIMES):
    """Positions at `times`, per-frame ms, strains and energies; None on instability."""
    c = build(sc, real, integrator, k, provot)
    want = {round(t * 60): t for t in times}
    snaps, ms, energy = {}, [], []
    e0, pen = None, 0.0
    try:
        for f in range(1, frames + 1):
            t0 = time.perf_counter()
            c.step()
            if timed:
                ti.sync()
                ms.append(1e3 * (time.perf_counter() - t0))
            if f in want:
                snaps[want[f]] = c.positions().astype(np.float64)
            if timed:
                st = c.stats()
                e = st["kinetic_energy"] + st["potential_energy"]
                e0 = e if e0 is None else e0
                energy.append(e)
                pen = max(pen, st["penetration"])
    except Unstable:
        return None
    strain = c.spring_strains((0, 1))
    v = c.velocities().astype(np.float64)
    m = c.m.to_numpy()[: len(v)].astype(np.float64)
    return {"snaps": snaps, "kinetic_energy": float(0.5 * np.sum(m * np.sum(v * v, axis=1))), "ms": statistics.median(ms[2:]) if len(ms) > 2 else None,
            "max_strain": float(strain.max()) if len(strain) else 0.0,
            "p99_strain": float(np.percentile(strain, 99)) if len(strain) else 0.0,
            "energy_drift": (energy[-1] - energy[0]) / max(abs(energy[0]), 1e-12) if energy else 0.0,
            "penetration": pen}


def reference(sc, provot, log, k_min=1):
    """(snapshots, k_ref, self-check change, kinetic energy at the end) of the float64
    reference of the same model (with or without Provot's limit): symplectic Euler at k, 2k
    and 4k substeps, Richardson-extrapolated (2 x(h/2) - x(h) cancels its first-order error),
    so that a second-order solver (BDF2) is measured against something more accurate than
    itself. The self-check is the change between the extrapolations from (k, 2k) and (2k, 4k)."""
    if sc.name == "spring":
        w = math.sqrt(40.0 / 0.1)          # the exact motion's kinetic energy at 0.5 s
        ke = 0.5 * 0.1 * (0.1 * w * math.sin(w * 0.5)) ** 2
        return {t: exact_spring(t) for t in TIMES}, None, 0.0, ke
    h = stability.max_stable_dt(grid.grid(sc), dataclasses.replace(sc, integrator="symplectic_euler"))
    k = max(k_min, math.ceil(32 * FRAME / h))
    a, b, c = (run(sc, "symplectic_euler", f * k, provot, ti.f64, timed=False) for f in (1, 2, 4))
    coarse = {t: 2 * b["snaps"][t] - a["snaps"][t] for t in TIMES}
    fine = {t: 2 * c["snaps"][t] - b["snaps"][t] for t in TIMES}
    change = max(rms(coarse[t], fine[t]) / sc.size for t in TIMES)
    log(f"  reference{' (Provot)' if provot else ''}: float64 symplectic Euler at "
        f"h = 1/{60 * k}, 1/{120 * k}, 1/{240 * k} s ({h * 240 * k:.0f}x below the limit "
        f"{h:.3g} s), extrapolated; the extrapolation moves by {change:.2e} of the size "
        f"from the coarser pair to the finer")
    return fine, 4 * k, change, 2 * c["kinetic_energy"] - b["kinetic_energy"]


def rms(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def study(quick=False, log=print):
    scenes_ = [spring_scene(), hanging(12)] + ([] if quick else [hanging(24)])
    ks = (1, 4, 16, 64) if quick else (1, 2, 4, 8, 16, 32, 64, 128)
    rows, refs = [], {}
    for sc in scenes_:
        log(f"{sc.name}:")
        for provot in ((False, True) if sc.strain_limit > 0 else (False,)):
            # a first-order method's error is ~ C h: the reference must be far below the
            # smallest step of the sweep for its own error not to count
            ref, kref, change, ref_ke = reference(sc, provot, log, k_min=16 * max(ks))
            key = sc.name + ("+provot" if provot else "")
            refs[key] = {"h": None if kref is None else FRAME / kref, "change_at_twice_h": change,
                         "times": list(TIMES)}
            for integrator in INTEGRATORS:
                for k in ks:
                    r = run(sc, integrator, k, provot)
                    row = {"scene": sc.name, "integrator": integrator + ("+provot" if provot else ""),
                           "dt": FRAME / k, "substeps": k, "stable": r is not None}
                    if r:
                        err = max(rms(r["snaps"][t], ref[t]) for t in TIMES) / sc.size
                        # stable: bounded shape and no energy created (the model only loses it)
                        sane = err < 0.5 and r["max_strain"] < 1.0 and r["energy_drift"] < 0.5
                        # artificial damping: the motion left at 0.5 s against the reference's
                        row["kinetic_energy_vs_reference"] = (
                            r["kinetic_energy"] / ref_ke if ref_ke > 0 else None)
                        row.update(ms_per_frame=r["ms"], error=err, max_strain=r["max_strain"],
                                   p99_strain=r["p99_strain"], energy_drift=r["energy_drift"],
                                   stable=bool(sane))
                    else:
                        row.update(ms_per_frame=None, error=None, max_strain=None)
                    rows.append(row)
                    log("  " + table_row(row))
            smallest = min((r["error"] for r in rows if r["scene"] == sc.name and r["stable"]
                            and r["integrator"].endswith("+provot") == provot), default=None)
            refs[key]["self_check_passed"] = bool(smallest is None or change < 0.1 * smallest)
        order(rows, sc.name, refs)
    out = {"rows": rows, "reference": refs, "float64_orders": float64_orders(log)}
    if not quick:
        out["damped_spring_orders"] = damped_orders(log)
        out["drape"] = drape_study(log)
    out["features"] = features(log)
    out["stability"] = limits(quick, log)
    return out


def drape_study(log):
    """Taichi's example scene: errors until 0.3 s (before the fall onto the ball turns chaotic),
    then over a whole second only penetration, strain and energy."""
    import scenes
    sc = scenes.load("drape")
    times = (0.15, 0.3)
    h = stability.max_stable_dt(grid.grid(sc), sc)
    kref = math.ceil(32 * FRAME / h)
    ref = run(sc, "symplectic_euler", kref, False, ti.f64, frames=18, timed=False, times=times)
    log(f"drape: reference float64 h = 1/{60 * kref} s ({h * 60 * kref:.0f}x below the limit)")
    rows = []
    for k in (27, 53, 106, 212):
        r = run(sc, "symplectic_euler", k, False, frames=18, times=times)
        long = run(sc, "symplectic_euler", k, False, frames=60)
        row = {"scene": "drape", "integrator": "symplectic_euler", "dt": FRAME / k, "substeps": k,
               "stable": bool(r and long)}
        if r and long:
            row.update(ms_per_frame=r["ms"], error=max(rms(r["snaps"][t], ref["snaps"][t])
                                                        for t in times) / sc.size,
                       max_strain=long["max_strain"], p99_strain=long["p99_strain"],
                       penetration=long["penetration"], energy_drift=long["energy_drift"])
        rows.append(row)
        log("  " + (table_row(row) if r and long else f"h=1/{60 * k} unstable") +
            (f"  penetration {row.get('penetration', 0):.1e} m" if r and long else ""))
    return rows


def features(log):
    """'Model only what a scene needs': on hanging (n = 24, h = 1/1920 s), what leaving out
    bend springs, shear springs or Provot's limit, or adding wind, changes in the answer
    (error against the full model's float64 reference) and in the cost."""
    sc = hanging(24)
    ref = run(sc, "symplectic_euler", 32 * 16, True, ti.f64, timed=False)
    variants = [("full model", {}), ("no bend springs", {"ks_bend": 0.0}),
                ("no shear springs", {"ks_shear": 0.0}), ("no strain limit", {"strain_limit": 0.0}),
                ("plus wind 3 m/s", {"wind": (3.0, 0.0, 1.0)})]
    rows = []
    log("what each feature changes (hanging 24x24, symplectic Euler, h = 1/1920 s):")
    for label, change in variants:
        v = dataclasses.replace(sc, **change).validate()
        r = run(v, "symplectic_euler", 32, v.strain_limit > 0)
        err = max(rms(r["snaps"][t], ref["snaps"][t]) for t in TIMES) / sc.size
        rows.append({"variant": label, "ms_per_frame": r["ms"], "change_from_full": err,
                     "max_strain": r["max_strain"]})
        log(f"  {label:<18} {r['ms']:7.2f} ms per frame, differs from the full model by "
            f"{err:.2e} of the size, max strain {r['max_strain']:.3f}")
    return rows


def limits(quick, log):
    """Each scene's largest stable symplectic Euler step: predicted before running (power
    iteration on the springs at rest, with damping) against bisection on real runs."""
    import scenes
    out = []
    cases = [("drape", "symplectic_euler")]
    if not quick:
        cases += [("drape", "explicit_euler"), ("hanging", "symplectic_euler"),
                  ("hanging", "explicit_euler"), ("tear", "symplectic_euler"),
                  ("flag", "symplectic_euler")]
    for name, integ in cases:
        sc = scenes.load(name)
        if name == "tear":                  # the grid this table was measured on
            from scenes.tear import SMALL
            sc = sc.with_overrides(SMALL)
        s0 = dataclasses.replace(sc, integrator=integ, strain_limit=0.0)
        pred = stability.max_stable_dt(grid.grid(s0), s0)
        meas = stability.measured_limit(sc, integ, t_end=0.2)
        out.append({"scene": name, "integrator": integ, "predicted_dt": pred,
                    "measured_dt": meas, "ratio": pred / meas})
        log(f"stability limit of {name} with {integ}: predicted {pred:.4g} s, measured "
            f"{meas:.4g} s (ratio {pred / meas:.3f}); the scene runs at {sc.dt:.4g} s")
    return out


def hanging(n):
    import scenes
    base = scenes.load("hanging")
    return dataclasses.replace(base, name=f"hanging{n}", n=n).validate()


def float64_orders(log, ks=(8, 32, 128)):
    """Each solver's observed order on hanging 12 (no Provot) in float64: float32 round-off
    puts a floor under the error near h = 1/7680 s, which hides a second-order solver's order
    in the float32 sweep."""
    sc = hanging(12)
    ref, _, _, _ = reference(sc, False, lambda s: None, k_min=16 * max(ks))
    return orders_against(sc, ref, ks, log)


def damped_orders(log, ks=(8, 32, 128), names=None):
    """Each solver's observed order in float64 on the damped spring, against its closed form:
    a damped case the one-spring case (no damper) cannot give, where a scheme that is second
    order in its damping term (Bridson's trapezoidal rule, BDF2) shows it."""
    sc = damped_spring_scene()
    return orders_against(sc, {t: exact_damped_spring(t) for t in TIMES}, ks, log, names)


def orders_against(sc, ref, ks, log, names=None):
    """Slope of log error over log h for every registered solver (or `names`), float64, no
    Provot."""
    from cloth import solvers
    out = {}
    for name in names or solvers.NAMES:
        errs = []
        for k in ks:
            r = run(sc, name, k, False, real=ti.f64, timed=False)
            errs.append(None if r is None else
                        max(rms(r["snaps"][t], ref[t]) for t in TIMES) / sc.size)
        if all(e for e in errs):
            slope = float(np.polyfit(np.log([FRAME / k for k in ks]), np.log(errs), 1)[0])
            out[name] = {"substeps": list(ks), "errors": errs, "order": slope}
            log(f"  float64 order of {name} on {sc.name} (h = 1/{60 * ks[0]} to 1/{60 * ks[-1]} s): "
                f"{slope:.2f} (errors {', '.join(f'{e:.1e}' for e in errs)})")
    return out


def order(rows, name, refs):
    """Observed order: slope of log error over log dt on the three smallest stable steps."""
    for integ in sorted({r["integrator"] for r in rows if r["scene"] == name}):
        pts = sorted((r["dt"], r["error"]) for r in rows
                     if r["scene"] == name and r["integrator"] == integ and r["stable"])[:3]
        if len(pts) >= 2 and all(e > 0 for _, e in pts):
            x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
            key = name + ("+provot" if integ.endswith("+provot") else "")
            refs[key].setdefault("observed_order", {})[integ] = float(np.polyfit(x, y, 1)[0])


def table_row(r):
    if r["ms_per_frame"] is None:
        return f"{r['integrator']:<24} h=1/{r['substeps'] * 60:<6} unstable"
    return (f"{r['integrator']:<24} h=1/{r['substeps'] * 60:<6} {r['ms_per_frame']:8.2f} ms  "
            f"error {r['error']:.2e}  max strain {r['max_strain']:.3f}  "
            f"drift {r['energy_drift']:+.2e}  " +
            (f"KE/ref {r['kinetic_energy_vs_reference']:.2f}  "
             if r.get("kinetic_energy_vs_reference") is not None else "") +
            f"{'stable' if r['stable'] else 'UNSTABLE'}")


def bench_study(quick=False, json_path=None, plot_path=None, out=sys.stdout):
    """The speed-versus-error study: table on stdout, JSON per the contract, plot as PNG."""
    from . import plot
    t0 = time.perf_counter()
    with pooled():
        res = study(quick=quick, log=lambda s: print(s, file=out, flush=True))
    res["machine"] = machine()
    res["machine"]["seconds"] = time.perf_counter() - t0
    for lim in res.get("stability", []):
        print(f"stability limit of {lim['scene']} ({lim['integrator']}): predicted "
              f"{lim['predicted_dt']:.4g} s, measured {lim['measured_dt']:.4g} s", file=out)
    for name, o in res.get("float64_orders", {}).items():
        print(f"hanging12 in float64: observed order of {name} {o['order']:.2f}", file=out)
    for name, o in res.get("damped_spring_orders", {}).items():
        print(f"damped spring in float64 (closed form): observed order of {name} "
              f"{o['order']:.2f}", file=out)
    for name, ref in res["reference"].items():
        orders = ", ".join(f"{k} {v:.2f}" for k, v in ref.get("observed_order", {}).items())
        check = "passed" if ref.get("self_check_passed", True) else "FAILED"
        print(f"{name}: observed order {orders or '-'}; reference self-check {check}", file=out)
    if plot_path:
        m = res["machine"]
        plot.work_precision(res, plot_path, f"{m['cpus']} CPUs, {m['processor']}, taichi {m['taichi']}")
        print(f"wrote {plot_path}", file=out)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(res, f, indent=1)
        print(f"wrote {json_path}", file=out)
    print(f"study took {res['machine']['seconds']:.0f} s", file=out)
    return 0


