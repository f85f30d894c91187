"""Golden runs: for every scene and every integrator at a small size, the stats rows of a few
dozen frames without the timing keys, plus a torn `tear` run. A refactoring that keeps the
physics keeps these rows; a change of the physics re-records them on purpose:

    python tests/golden.py          re-record every run on this CPU (tests/data/golden.json)
    python tests/golden.py --new    record only the runs the file lacks (a new solver, say)
    python tests/golden.py fold flap    re-record the runs whose names start so (a change of
                                    the physics there); other CPUs' rows of them, now stale,
                                    are dropped

Float32 rounding follows the CPU (LLVM compiles for the host's vector instructions and tunes
for its chip), so the file keeps one set of rows per kind of CPU (keyed by `machine()`), and
each recording also keeps a run of this CPU with Taichi's fast_math off (PERTURBED), whose
rounding differs as another CPU's does. The test (test_golden.py) compares on any CPU:

- with the reference rows (`reference()`: the first set in the file's key order that has the
  run), over the run's horizon: the frames before any two recorded sets of the run differ by
  more than CHAOS of a key's scale (its largest magnitude in the run) or in a count; at
  least one frame. Explicit Euler past its step limit, held by Provot, is chaotic from the
  first frame (its kinetic energy differs 3 % between CPUs after one frame); a rip's horizon
  ends with its first tear event that CPUs place in different frames.
- counts, flags and names exactly; a float within MARGIN times the largest difference between
  any two recorded sets at that frame or before (the envelope), plus FLOOR of its scale.
- bit for bit where this CPU has rows of its own (a rerun on the same kind of CPU).

How the figures were chosen: an AMD family 23 CPU nobody had recorded differed from the
nearest set by 2e-7 of a key's scale at frame 8 (drape/bdf2's kinetic energy), so FLOOR =
1e-5 leaves fifty times that where the sets agree bit for bit; a contact depth's scale is
tiny, so it has an absolute floor (ABSOLUTE). MARGIN and CHAOS come from leaving each CPU's
set out in turn and comparing it, as an unrecorded CPU, with the reference and spread of the
others (the four CPU sets and the fast_math run: AMD family 25 with and without AVX-512, the
older vendor-less AVX2 and AVX-512 sets): MARGIN 4 with CHAOS 2.5e-3 failed two runs at the
last frame of their horizon, MARGIN 10 with CHAOS 1e-3 none, with horizons of 15.6 frames on
average (a planted change of 1e-4 in gravity still fails: test_golden.py).
"""
import collections
import dataclasses
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PATH = os.path.join(HERE, "data", "golden.json")
FRAMES = 24
TIMING = ("sim_ms", "render_ms")
PERTURBED = " fast_math=False"     # suffix of the key of a recording's second, perturbed run
CHAOS, MARGIN, FLOOR = 1e-3, 10.0, 1e-5
ABSOLUTE = {"penetration": 1e-6}    # m: depths below this are contact round-off (the invariants' bound)


def cpu_info():
    """/proc/cpuinfo's first processor as {key: value} (empty where there is none)."""
    info = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if not line.strip():
                    break
                k, _, v = line.partition(":")
                info[k.strip()] = v.strip()
    except OSError:
        pass
    return info


def machine(vendor=True):
    """The CPU LLVM's code follows, as one line ("x86_64 AuthenticAMD/25 avx2 fma", say): the
    vendor and family (LLVM tunes for the host's chip: an AMD and an Intel CPU with the same
    vector instructions round differently) and the vector features. vendor=False: the older
    key without them, which rows recorded before it are filed under."""
    import platform
    info = cpu_info()
    flags = set((info.get("flags") or info.get("Features") or "").split())
    wanted = ("avx512f", "avx2", "fma", "sse4_2", "asimd", "sve")
    chip = [f"{info['vendor_id']}/{info.get('cpu family', '?')}"] if vendor and "vendor_id" in info else []
    return " ".join([platform.machine()] + chip + [w for w in wanted if w in flags])


def own_rows(every=None):
    """The rows recorded on this kind of CPU ({} where none were)."""
    every = load() if every is None else every
    return every.get(machine(), {})


def reference(name, every=None):
    """The rows the test compares with on every CPU: the first set in the file's key order
    that has the run."""
    every = load() if every is None else every
    for key in sorted(every):
        if name in every[key]:
            return every[key][name]
    return None


def is_count(v):
    return isinstance(v, (bool, int, str)) or v is None


def scales(rows):
    """A float key's scale in a run: its largest finite magnitude (1 where that is 0)."""
    out = {}
    for r in rows:
        for k, v in r.items():
            if not is_count(v) and math.isfinite(v):
                out[k] = max(out.get(k, 0.0), abs(v))
    return {k: v or 1.0 for k, v in out.items()}


Spread = collections.namedtuple("Spread", "horizon envelope scale blowup")


def spread(name, every=None):
    """A run's Spread from every recorded set of it: the horizon; envelope[f][key], the
    largest difference between two sets at frame f or before; each key's scale; and blowup,
    the frame every set blew up in where they all agree on it (else None)."""
    every = load() if every is None else every
    runs = [every[key][name] for key in sorted(every) if name in every[key]]
    scale = scales(runs[0])
    length = min(len(r) for r in runs)
    horizon, envelope, worst = length, [], {}
    for f in range(length):
        rows = [r[f] for r in runs]
        for k in rows[0]:
            vals = [r.get(k) for r in rows]
            if is_count(vals[0]):
                if any(v != vals[0] for v in vals) and horizon == length:
                    horizon = f
                continue
            finite = [v for v in vals if v is not None and math.isfinite(v)]
            d = max(finite) - min(finite) if len(finite) == len(vals) else math.inf
            worst[k] = max(worst.get(k, 0.0), d)
            if d > CHAOS * scale.get(k, 1.0) and horizon == length:
                horizon = f
        envelope.append(dict(worst))
    if any(len(r) != len(runs[0]) for r in runs):
        horizon = min(horizon, length - 1)
    ends = [r[-1].get("unstable_at_frame") for r in runs]
    blowup = ends[0] if ends[0] is not None and all(e == ends[0] for e in ends) else None
    return Spread(max(horizon, 1), envelope, scale, blowup)


def differences(got, want, spread):
    """What differs between a run's rows and the reference, in words (empty when they agree
    within the tolerance over the horizon, and blow up in the same frame where every recorded
    set did)."""
    horizon, envelope, scale = spread.horizon, spread.envelope, spread.scale
    out = []
    if spread.blowup is not None and got[-1].get("unstable_at_frame") != spread.blowup:
        out.append(f"the run ends with {got[-1]} where every recorded set blew up in frame "
                   f"{spread.blowup}")
    if len(got) != len(want) and min(len(got), len(want)) < horizon:
        out.append(f"{len(got)} rows against {len(want)}")
    for f, (a, b) in enumerate(zip(got[:horizon], want[:horizon])):
        for k, v in b.items():
            u = a.get(k)
            if is_count(v) or u is None or is_count(u):
                if u != v:
                    out.append(f"frame {f + 1} {k}: {u} against {v}")
                continue
            if not math.isfinite(v) or not math.isfinite(u):
                if not (u == v or u != u and v != v):
                    out.append(f"frame {f + 1} {k}: {u} against {v}")
                continue
            env = envelope[min(f, len(envelope) - 1)].get(k, 0.0)
            tol = MARGIN * env + max(FLOOR * scale.get(k, 1.0), ABSOLUTE.get(k, 0.0))
            if abs(u - v) > tol:
                out.append(f"frame {f + 1} {k}: {u!r} against {v!r} (tolerance {tol:.3g})")
    return out


def cases():
    """(name, scene) pairs: each scene at n = 12 (drape at 16, one kilogram a particle as in
    Taichi's example) under each integrator, and the tear scene's scripted rip at n = 16."""
    import scenes
    from cloth.scene import INTEGRATORS
    out = []
    from helpers import small_tear
    for name in scenes.ORDER:
        # the tear rows were recorded on the tear scene's old grid
        sc = small_tear() if name == "tear" else scenes.load(name)
        n = 16 if name == "drape" else 12
        small = dataclasses.replace(sc, n=n, mass=sc.mass * (n / sc.n) ** 2 if name != "drape"
                                    else float(n * n), size=(n - 1) / n if name == "drape" else sc.size,
                                    kd=1e4 / n if name == "drape" else sc.kd, jitter=0.0)
        for integ in INTEGRATORS:
            out.append((f"{name}/{integ}", dataclasses.replace(small, integrator=integ).validate(), FRAMES))
        if sc.strain_limit > 0:         # explicit Euler without Provot: the frame it blows up
            out.append((f"{name}-noprovot/explicit_euler",
                        dataclasses.replace(small, integrator="explicit_euler", strain_limit=0.0,
                                            tear_strain=0.0).validate(), 300))
    rip = dataclasses.replace(small_tear(), n=16, mass=0.4).validate()
    for integ in ("symplectic_euler", "xpbd"):
        out.append((f"tear-rip16/{integ}", dataclasses.replace(rip, integrator=integ).validate(), 90))
    return out


def run(sc, frames):
    """Stats rows (timing keys left out) of `frames` frames with the scene's scripted drags;
    an instability ends the list with {"unstable_at_frame": F}."""
    from cloth import Cloth, Unstable
    from cloth.script import DragScript
    c = Cloth(sc)
    script = DragScript(c, sc.drags)
    rows = []
    try:
        for _ in range(frames):
            script.before_frame()
            c.step()
            rows.append({k: v for k, v in c.stats().items() if k not in TIMING})
    except Unstable as e:
        rows.append({"unstable_at_frame": e.frame})
    return rows


def load():
    """{machine: {case: rows}} from the file."""
    return json.load(open(PATH)) if os.path.exists(PATH) else {}


def record(only_new=False, prefixes=()):
    """Record this CPU's rows, and the same runs with fast_math off under PERTURBED (one
    Taichi program each: ti.init's options hold for a whole program)."""
    sys.path.insert(0, os.path.dirname(HERE))
    import cloth  # noqa: F401
    import taichi as ti
    from cloth.runtime import init
    every = load()
    names = []
    for key, fast in ((machine(), True), (machine() + PERTURBED, False)):
        ti.reset()
        init("cpu", fast_math=fast)
        mine = dict(every.get(key, {})) if only_new or prefixes else {}
        for name, sc, frames in cases():
            again = any(name.startswith(p) for p in prefixes)
            was = mine.get(name)
            if name not in mine or again:
                mine[name] = run(sc, frames)
            if again and key == machine() and mine[name] != was:
                names.append(name)
        every[key] = mine
    for name in names:                  # a physics change: the rows of other CPUs are stale
        for other, rows in every.items():
            if not other.startswith(machine()) and rows.pop(name, None) is not None:
                print(f"dropped '{other}' rows of {name} (stale: record them there)")
    every = {k: v for k, v in every.items() if v}
    with open(PATH, "w") as f:
        json.dump(every, f, indent=0, sort_keys=True)
    print(f"wrote {PATH}: {len(every[machine()])} runs on '{machine()}', and with fast_math "
          f"off ({len(every)} sets)")


if __name__ == "__main__":
    record(only_new="--new" in sys.argv, prefixes=[a for a in sys.argv[1:] if a != "--new"])
