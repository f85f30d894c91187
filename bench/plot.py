"""A log-log work-precision plot (error against ms per frame) drawn with Pillow: one panel a
scene, one curve an integrator, unstable runs as crosses on the top edge, the Pareto front
(runs no other run beats in both speed and error) as a dashed grey line."""
import math

from PIL import Image, ImageDraw

from cloth import solvers


def lighter(rgb, t=0.45):
    return tuple(round(c + (255 - c) * t) for c in rgb)


# the registry's colour a solver, lighter with Provot's limit
COLOURS = {**{s.name: s.colour for s in solvers.SOLVERS.values()},
           **{s.name + "+provot": lighter(s.colour) for s in solvers.SOLVERS.values()}}
W, H, M = 440, 360, 58


def decades(lo, hi):
    return range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)


def panel(draw, ox, rows, title):
    ok = [r for r in rows if r["stable"]]
    xs = [r["ms_per_frame"] for r in rows if r["ms_per_frame"]]
    ys = [r["error"] for r in ok] or [1e-3, 1e-1]
    if not xs:
        return
    x0, x1 = 10 ** min(decades(min(xs), max(xs))), 10 ** max(decades(min(xs), max(xs)))
    y0, y1 = 10 ** min(decades(min(ys), max(ys))), 10 ** max(decades(min(ys), max(ys)))
    if x1 <= x0:
        x1 = x0 * 10
    if y1 <= y0:
        y1 = y0 * 10

    def px(x, y):
        u = (math.log10(x) - math.log10(x0)) / (math.log10(x1) - math.log10(x0))
        v = (math.log10(y) - math.log10(y0)) / (math.log10(y1) - math.log10(y0))
        return ox + M + u * (W - 1.5 * M), H - M - v * (H - 1.8 * M)
    draw.rectangle([ox + M, 0.8 * M, ox + W - 0.5 * M, H - M], outline=(90, 90, 90))
    for d in decades(x0, x1):
        x, _ = px(10 ** d, y0)
        draw.line([x, H - M, x, H - M + 5], fill=(90, 90, 90))
        draw.text((x - 12, H - M + 8), f"1e{d}", fill=(40, 40, 40))
    for d in decades(y0, y1):
        _, y = px(x0, 10 ** d)
        draw.line([ox + M - 5, y, ox + M, y], fill=(90, 90, 90))
        draw.text((ox + 8, y - 6), f"1e{d}", fill=(40, 40, 40))
    draw.text((ox + M, 0.8 * M - 34), title, fill=(0, 0, 0))
    draw.text((ox + W / 2 - 40, H - 22), "ms per frame", fill=(40, 40, 40))
    draw.text((ox + 4, 0.8 * M - 16), "error / size", fill=(40, 40, 40))
    front, best = [], float("inf")
    for r in sorted(ok, key=lambda r: r["ms_per_frame"]):
        if r["error"] < best:
            front.append(px(r["ms_per_frame"], r["error"]))
            best = r["error"]
    for a, b in zip(front, front[1:]):
        for t in range(0, 10, 2):
            p = [a[i] + (b[i] - a[i]) * t / 10 for i in (0, 1)]
            q = [a[i] + (b[i] - a[i]) * (t + 1) / 10 for i in (0, 1)]
            draw.line([*p, *q], fill=(150, 150, 150), width=3)
    names = sorted({r["integrator"] for r in rows})
    for k, name in enumerate(names):
        col = COLOURS.get(name, (0, 0, 0))
        pts = sorted((r["ms_per_frame"], r["error"]) for r in ok if r["integrator"] == name)
        pp = [px(*p) for p in pts]
        if len(pp) > 1:
            draw.line(pp, fill=col, width=2)
        for x, y in pp:
            draw.ellipse([x - 3, y - 3, x + 3, y + 3], fill=col)
        for r in rows:
            if r["integrator"] == name and not r["stable"] and r["ms_per_frame"]:
                x, _ = px(r["ms_per_frame"], y1)
                y = 0.8 * M + 6
                draw.line([x - 4, y - 4, x + 4, y + 4], fill=col, width=2)
                draw.line([x - 4, y + 4, x + 4, y - 4], fill=col, width=2)
        # bottom left: fast and accurate at once, the corner no method reaches
        ly = H - M - 10 - 14 * (len(names) - 1 - k)
        draw.line([ox + M + 8, ly, ox + M + 26, ly], fill=col, width=3)
        draw.text((ox + M + 30, ly - 6), name.replace("_euler", ""), fill=(40, 40, 40))


def work_precision(result, path, machine=""):
    scenes = []
    for r in result["rows"]:
        if r["scene"] not in scenes:
            scenes.append(r["scene"])
    img = Image.new("RGB", (W * len(scenes), H + 20), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    for i, name in enumerate(scenes):
        panel(draw, i * W, [r for r in result["rows"] if r["scene"] == name], name)
    draw.text((8, H + 4), f"x: unstable (top edge); dashed: Pareto front. {machine}",
              fill=(60, 60, 60))
    img.save(path)
