"""The study's log-log work-precision plot (error against ms per frame) with matplotlib: one
panel a scene, one curve an integrator in its registry colour (lighter with Provot's limit),
unstable runs as crosses on the top edge, the Pareto front (runs no other run beats in both
speed and error) as a dashed grey line. PNG or SVG by the file's name."""
from matplotlib.figure import Figure

from cloth import solvers


def lighter(rgb, t=0.45):
    return tuple(round(c + (255 - c) * t) for c in rgb)


# the registry's colour a solver, lighter with Provot's limit (RGB 0-255)
COLOURS = {**{s.name: s.colour for s in solvers.SOLVERS.values()},
           **{s.name + "+provot": lighter(s.colour) for s in solvers.SOLVERS.values()}}


def rgb(name):
    return tuple(c / 255 for c in COLOURS.get(name, (0, 0, 0)))


def label(name):
    base, _, provot = name.partition("+")
    info = solvers.SOLVERS.get(base)
    return (info.label if info else base) + (" + Provot" if provot else "")


def pareto(ok):
    """Stable runs no other run beats in both speed and error, fastest first."""
    front, best = [], float("inf")
    for r in sorted(ok, key=lambda r: r["ms_per_frame"]):
        if r["error"] < best:
            front.append((r["ms_per_frame"], r["error"]))
            best = r["error"]
    return front


def panel(ax, rows, title):
    ok = [r for r in rows if r["stable"] and r["ms_per_frame"] and r["error"]]
    front = pareto(ok)
    if len(front) > 1:
        ax.plot(*zip(*front), "--", color="0.6", lw=2.5, zorder=1, label="Pareto front")
    for name in sorted({r["integrator"] for r in rows}):
        pts = sorted((r["ms_per_frame"], r["error"]) for r in ok if r["integrator"] == name)
        if pts:
            ax.plot(*zip(*pts), "o-", color=rgb(name), ms=4, lw=1.5, label=label(name), zorder=2)
        bad = [r["ms_per_frame"] for r in rows
               if r["integrator"] == name and not r["stable"] and r["ms_per_frame"]]
        if bad:     # unstable: on the top edge, in axes coordinates for y
            ax.plot(bad, [0.97] * len(bad), "x", color=rgb(name), ms=6, mew=2,
                    transform=ax.get_xaxis_transform(), clip_on=False, zorder=3)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("ms per frame")
    ax.set_ylabel("error / size")
    ax.set_title(title, fontsize=10)
    ax.grid(which="major", alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")


def work_precision(result, path, machine=""):
    scenes = []
    for r in result["rows"]:
        if r["scene"] not in scenes:
            scenes.append(r["scene"])
    fig = Figure(figsize=(4.4 * max(1, len(scenes)), 3.9), layout="constrained")
    axes = fig.subplots(1, max(1, len(scenes)), squeeze=False)[0]
    for ax, name in zip(axes, scenes):
        panel(ax, [r for r in result["rows"] if r["scene"] == name], name)
    fig.suptitle(f"x: unstable (top edge); dashed: Pareto front. {machine}", fontsize=8,
                 y=0.02, va="bottom")
    fig.get_layout_engine().set(rect=(0, 0.05, 1, 0.95))
    fig.savefig(path, dpi=100)
