"""Refinement study: does the material stay the same as the grid gets finer?

    python -m bench.refinement [--sizes 16,32,64,128] [--seconds 4] [--rule membrane|rope]
                               [--cases stretch,cantilever] [--set KEY=VALUE ...] [--json FILE]

The `tear` scene's sheet at n x n, settled under gravity (no hand, no tearing, no Provot limit,
linear drag to settle), in two cases: `stretch`, hung by its whole top edge (the stretch is set
by the in-plane springs), and `droop`, hung by its two top corners (the top edge sags between
them, shaped by shear and bending). Each settled shape is sampled at the same (u, v) points by
bilinear interpolation of the grid, and each size is compared with the next: the RMS
difference of the sampled positions (m) should shrink as n doubles; its observed rate is
log2 of the ratio of successive differences. Under the rope rule (k = ks / L for every spring)
the sheet stiffens with n instead and the stretch halves at each doubling.

--set runs the same sheets under other settings (as main.py's --set: substeps=K alone also
sets dt = 1/60/K): `--set integrator=xpbd substeps=20` asks whether a faster solver keeps the
material, or buys its speed by going soft (the tear-at-scale issue: the settled stretch within
1.5 times the converged 1.85 mm).
"""
import dataclasses
import json
import math

import numpy as np

import scenes
from cloth import Cloth, stability

from .common import Parser

SAMPLES = 9                 # (u, v) sample points a side
CASES = ("stretch", "cantilever")


def placement(case, n):
    """stretch: hung by its whole top edge. cantilever: horizontal, clamped along one edge (its
    first two columns held, so the clamp has a slope), falling and bent under its weight. A
    sheet held at single points would not do: a membrane's displacement under a point support
    grows without bound as the grid refines (the sag of a sheet held by two corners grew 9.5,
    11.9, 14.0, 15.8 mm from n = 16 to 128)."""
    if case == "stretch":
        return {"pinned_edges": ("v0",), "pins": ()}
    rows = [(c / (n - 1), j / (n - 1)) for c in (0, 1) for j in range(n)]
    return {"pinned_edges": (), "pins": tuple(rows), "axis_v": (0.0, 0.0, 1.0),
            "origin": (-0.5, 1.6, -0.5)}


def sheet(case, n, rule="membrane", overrides=()):
    """The tear scene's sheet at n x n for `case`, with the same total mass, the rope rule's
    values converted at its own n = 32 when rule == 'rope', and substeps at 0.8 of the limit;
    then any --set overrides (KEY=VALUE strings, as main.py's --set: substeps=K alone sets
    dt to a frame over K)."""
    base = scenes.load("tear")
    sc = dataclasses.replace(base, name=f"{case}{n}", n=n, drags=(), tear_strain=0.0,
                             strain_limit=0.0, ground=None, drag=3.0, drag_model="linear",
                             **placement(case, n))
    if rule == "rope":                      # the old rule, with the values it had at n = 32
        sc = dataclasses.replace(sc, spring_scaling="rope", ks=30.0, ks_shear=6.0, ks_bend=0.5)
    sc = sc.validate()
    sc = dataclasses.replace(sc, substeps=stability.stable_substeps(sc),
                             dt=sc.frame_time / stability.stable_substeps(sc)).validate()
    return sc.with_overrides(list(overrides)) if overrides else sc


def settle(sc, seconds):
    c = Cloth(sc)
    for _ in range(round(seconds * sc.fps)):
        c.step()
    return c.positions().astype(np.float64).reshape(sc.n, sc.n, 3)


def sample(x, k=SAMPLES):
    """Positions at k x k uniform (u, v) points by bilinear interpolation of the n x n grid."""
    n = x.shape[0]
    t = np.linspace(0.0, 1.0, k) * (n - 1)
    i0 = np.minimum(np.floor(t).astype(int), n - 2)
    f = (t - i0)[:, None]
    rows = x[i0] * (1 - f)[:, :, None] + x[i0 + 1] * f[:, :, None]           # along u
    return rows[:, i0] * (1 - f.T)[:, :, None] + rows[:, i0 + 1] * f.T[:, :, None]


def study(case, sizes, seconds, rule="membrane", overrides=()):
    """Rows: n, substeps, the sampled shape's key figures, and the RMS difference to the
    previous size with its observed rate."""
    rows, prev, prev_d = [], None, None
    for n in sizes:
        sc = sheet(case, n, rule, overrides)
        s = sample(settle(sc, seconds))
        rest = sample(np.asarray(Cloth(sc).positions(), float).reshape(n, n, 3))
        if case == "stretch":           # how much longer the sheet hangs, top to bottom edge
            figure = float((s[:, 0, 1] - s[:, -1, 1]).mean() - (rest[:, 0, 1] - rest[:, -1, 1]).mean())
        else:                           # how far the free edge came down
            figure = float((rest[-1, :, 1] - s[-1, :, 1]).mean())
        row = {"case": case, "rule": rule, "n": n, "substeps": sc.substeps, "figure_m": figure}
        if prev is not None:
            d = float(np.sqrt(((s - prev) ** 2).sum(-1).mean()))
            row["diff_to_previous_m"] = d
            if prev_d:
                row["rate"] = math.log2(prev_d / d) if d > 0 else math.inf
            prev_d = d
        rows.append(row)
        prev = s
    return rows


def main(argv=None):
    ap = Parser(prog="python -m bench.refinement", description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="16,32,64,128")
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--rule", default="membrane", choices=("membrane", "rope"))
    ap.add_argument("--cases", default=",".join(CASES), help="stretch, cantilever or both")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="scene overrides for every sheet, as main.py's --set (integrator=xpbd ...)")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in a.sizes.split(",")]
    except ValueError:
        ap.error(f"--sizes: '{a.sizes}' is not a comma-separated list of grid sizes")
    if min(sizes) < 4:
        ap.error("--sizes: every size must be at least 4")
    cases = [c for c in a.cases.split(",") if c]
    if not cases:
        ap.error(f"--cases: name one or both of {', '.join(CASES)}")
    for c in cases:
        if c not in CASES:
            ap.error(f"--cases: '{c}' is not one of {', '.join(CASES)}")
    sheet(cases[0], sizes[0], a.rule, a.set)        # a bad --set: one line, before any run
    out = []
    print(f"refinement ({a.rule} rule{', ' + ' '.join(a.set) if a.set else ''}), settled after "
          f"{a.seconds:g} s; differences between successive sizes at {SAMPLES} x {SAMPLES} "
          f"common (u, v) points")
    print("| case | n | substeps | stretch or tip drop (mm) | RMS difference to the previous n (mm) | rate |")
    print("| --- | --- | --- | --- | --- | --- |")
    for case in cases:
        for r in study(case, sizes, a.seconds, a.rule, a.set):
            out.append(r)
            d, rate = r.get("diff_to_previous_m"), r.get("rate")
            print(f"| {case} | {r['n']} | {r['substeps']} | {1e3 * r['figure_m']:.2f} | "
                  f"{'' if d is None else f'{1e3 * d:.3f}'} | "
                  f"{'' if rate is None else f'{rate:.2f}'} |", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": out}, f, indent=1)
    return 0


if __name__ == "__main__":
    from .common import run_tool
    run_tool(main)
