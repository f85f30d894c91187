"""Figures with matplotlib (no pyplot: nothing here touches a global backend, so the same code
serves the command line, the tests and a notebook): any --stats file as energy, strain and
tearing over time, and a cloth's strain histogram. PNG or SVG by the file's name."""
import csv
import json
import os

import numpy as np
from matplotlib.figure import Figure

from cloth import solvers

FORMATS = (".png", ".svg")
ENERGY = (("kinetic_energy", "kinetic", "-"), ("potential_energy", "potential", "--"),
          ("total", "total", ":"))


class FigureError(ValueError):
    """A stats file or figure name that cannot be used; the message is one line."""


def colour_of(integrator, k=0):
    """The solver registry's colour (matplotlib 0-1 RGB), else the k-th of matplotlib's cycle."""
    info = solvers.SOLVERS.get(integrator)
    if info is not None:
        return tuple(c / 255 for c in info.colour)
    return f"C{k % 10}"


def check_out(out):
    if not out or not out.lower().endswith(FORMATS):
        raise FigureError(f"--out {out}: a figure must end in .png or .svg")
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise FigureError(f"--out {out}: folder {folder} does not exist")


def _number(text):
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def read_stats(path):
    """The rows of a --stats file: JSON lines, or CSV (a .csv name; numbers parsed)."""
    if not os.path.isfile(path):
        raise FigureError(f"{path}: no such stats file")
    rows = []
    with open(path, newline="") as f:
        if path.lower().endswith(".csv"):
            for row in csv.DictReader(f):
                rows.append({k: _number(v) for k, v in row.items() if v not in ("", None)})
        else:
            for k, line in enumerate(f, 1):
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    raise FigureError(f"{path}: line {k} is not JSON (expected one --stats row "
                                      f"a line, or a .csv file)") from None
                if not isinstance(row, dict):
                    raise FigureError(f"{path}: line {k} is not a stats row")
                rows.append(row)
    if not rows:
        raise FigureError(f"{path}: no stats rows")
    need = ("t", "kinetic_energy", "potential_energy", "max_strain", "torn")
    missing = [k for k in need if k not in rows[0]]
    if missing:
        raise FigureError(f"{path}: not a --stats file (no {', '.join(missing)})")
    return rows


def series(paths):
    """[(label, integrator or None, {key: array})], one a file, or one a copy where rows carry
    a `copy` key (--compare)."""
    out = []
    for path in paths:
        rows = read_stats(path)
        name = os.path.splitext(os.path.basename(path))[0]
        groups = {}
        for r in rows:
            groups.setdefault(r.get("copy"), []).append(r)
        for copy, rs in groups.items():
            label = name if copy is None else f"{name}: {rs[0].get('copy_label', copy)}"
            if len(paths) == 1 and copy is not None:
                label = str(rs[0].get("copy_label", copy))
            cols = {k: np.array([float(r.get(k, np.nan)) for r in rs])
                    for k in ("t", "kinetic_energy", "potential_energy", "max_strain", "torn")}
            cols["total"] = cols["kinetic_energy"] + cols["potential_energy"]
            out.append((label, rs[0].get("integrator"), cols))
    return out


def stats_figure(paths, title=None):
    """Energy (kinetic, potential, total) over time, max strain and torn springs: one axis
    each, every file (or copy) a labelled colour on it."""
    data = series(paths)
    fig = Figure(figsize=(7.0, 7.0), layout="constrained")
    ax_e, ax_s, ax_t = fig.subplots(3, 1, sharex=True)
    # the registry's colours where they tell the series apart, else matplotlib's cycle
    by_solver = len({integrator for _, integrator, _ in data}) == len(data)
    for k, (label, integrator, c) in enumerate(data):
        col = colour_of(integrator if by_solver else None, k)
        for key, name, style in ENERGY:
            ax_e.plot(c["t"], c[key], style, color=col, label=f"{label}, {name}" if len(data) > 1
                      else name)
        ax_s.plot(c["t"], c["max_strain"], color=col, label=label)
        ax_t.step(c["t"], c["torn"], where="post", color=col, label=label)
    ax_e.set_ylabel("energy (J)")
    ax_s.set_ylabel("max strain")
    ax_t.set_ylabel("springs torn")
    ax_t.set_xlabel("t (s)")
    ax_e.legend(fontsize=7, ncol=1 if len(data) == 1 else 2)
    if len(data) > 1:
        ax_s.legend(fontsize=7)
    for ax in (ax_e, ax_s, ax_t):
        ax.grid(alpha=0.3)
    ax_e.set_title(title or ", ".join(os.path.basename(p) for p in paths), fontsize=9)
    return fig


def strain_histogram(cloth, bins=40, title=None):
    """Strain of the live structural and shear springs (seed eq. 4's l/L - 1), with Provot's
    limit and the tear threshold marked where the cloth has them."""
    e = cloth.spring_strains((0, 1))
    sc = cloth.params
    fig = Figure(figsize=(6.0, 3.2), layout="constrained")
    ax = fig.subplots()
    ax.hist(e, bins=bins, color=colour_of(sc.integrator), alpha=0.85)
    if sc.strain_limit > 0:
        ax.axvline(sc.strain_limit, color="k", ls="--", lw=1, label=f"Provot {sc.strain_limit:g}")
    if sc.tear_strain > 0:
        ax.axvline(sc.tear_strain, color="r", ls=":", lw=1, label=f"tear {sc.tear_strain:g}")
    ax.set_xlabel("strain l/L - 1")
    ax.set_ylabel("springs")
    ax.set_title(title or f"{sc.name}, {sc.integrator}, t = {cloth.time:.2f} s", fontsize=9)
    if sc.strain_limit > 0 or sc.tear_strain > 0:
        ax.legend(fontsize=7)
    return fig


def save(fig, out, dpi=100):
    check_out(out)
    fig.savefig(out, dpi=dpi)
    return out


def plot_stats(paths, out):
    """--plot: the stats figure of these files to out (PNG or SVG)."""
    check_out(out)
    return save(stats_figure(paths), out)
