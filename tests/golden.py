"""Golden runs: for every scene and every integrator at a small size, the stats rows of a few
dozen frames without the timing keys, plus a torn `tear` run. A refactoring that keeps the
physics keeps these rows bit for bit; a change of the physics re-records them on purpose:

    python tests/golden.py          re-record every run (tests/data/golden.json)
    python tests/golden.py --new    record only the runs the file lacks (a new solver, say)
    python tests/golden.py fold flap    re-record the runs whose names start so (a change of
                                    the physics there); other CPUs' rows of them, now stale,
                                    are dropped, and the test skips them there until recorded

Float32 rounding follows the CPU's vector instructions (LLVM compiles for the host), so the file
keeps one set of rows per kind of CPU (keyed by `machine()`, or for rows recorded before the key
had the vendor, by `machine(vendor=False)`: `rows_here()` reads its own, and the older key's for
the runs its own lacks); recording replaces only this CPU's set. A CPU with neither skips the golden test with that reason.
"""
import dataclasses
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PATH = os.path.join(HERE, "data", "golden.json")
FRAMES = 24
TIMING = ("sim_ms", "render_ms")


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


def rows_here(every=None):
    """This CPU's rows: those under its own key, and for the runs it lacks, those under the
    older key without the vendor (None where neither key is in the file)."""
    every = load() if every is None else every
    own, old = every.get(machine()), every.get(machine(vendor=False))
    if own is None and old is None:
        return None
    return {**(old or {}), **(own or {})}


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
    sys.path.insert(0, os.path.dirname(HERE))
    import cloth  # noqa: F401
    from cloth.runtime import init
    init("cpu")
    every = load()
    # this CPU's own key holds what is recorded here; the runs the older key already gives it
    # (rows_here) are not copied
    mine = dict(every.get(machine(), {})) if only_new or prefixes else {}
    have = (rows_here(every) or {}) if only_new or prefixes else {}
    for name, sc, frames in cases():
        again = any(name.startswith(p) for p in prefixes)
        was = have.get(name)
        if name not in have or again:
            mine[name] = run(sc, frames)
        if again and mine[name] != was:
            for other, rows in every.items():
                if other != machine() and rows.pop(name, None) is not None:
                    print(f"dropped '{other}' rows of {name} (stale: record them there)")
    every[machine()] = mine
    with open(PATH, "w") as f:
        json.dump(every, f, indent=0, sort_keys=True)
    print(f"wrote {PATH}: {len(mine)} runs on '{machine()}' ({len(every)} kinds of CPU)")


if __name__ == "__main__":
    record(only_new="--new" in sys.argv, prefixes=[a for a in sys.argv[1:] if a != "--new"])
