"""Tearcloth: a real-time, tearable cloth simulator on Taichi.

    python main.py                      the app (GGUI window), scene "tear"
    python main.py --help               every mode's usage line (MODES, below) and its options

Exit codes: 0 done, 1 simulation unstable, 2 bad command line or parameter, 130 interrupted
(Ctrl-C), 143 terminated (SIGTERM; ended as Ctrl-C ends it: files closed, the cache kept).
"""
import argparse
import os
import sys

EXIT_USAGE = 2


class Parser(argparse.ArgumentParser):
    def error(self, message):
        fail(message)


def fail(message):
    print(f"main.py: error: {message}", file=sys.stderr)
    sys.exit(EXIT_USAGE)


class Mode:
    """A mode of main.py: the flags that pick it (all given; the first is its mode flag, the
    others narrow it: --bench --scene), how the help and the errors name it, the options it
    takes beyond COMMON, and the ones it must have or must not."""

    def __init__(self, name, label, usage, picked_by, takes=(), needs=(), refuses=()):
        self.name, self.label, self.usage, self.picked_by = name, label, usage, set(picked_by)
        self.flag = picked_by[0] if picked_by else None
        self.takes, self.needs, self.refuses = set(takes), dict(needs), dict(refuses)


# The contract's "options for every mode" (../shared/DESIGN.md, section 1) and the modes,
# declared once: the help, the mode a command line picks and the check that every option given
# goes with it read this table. The first mode whose flags are all given is picked.
COMMON = {"scene", "set", "stats", "arch", "fps", "width", "height", "seed"}
MODES = (
    Mode("plot", "--plot", "--plot STATS.jsonl [STATS2.jsonl ...] --out FIG.png|.svg", ["plot"],
         takes=["out"], needs={"out": "--plot needs --out FIG.png or FIG.svg"}),
    Mode("list_lessons", "--list-lessons", "--list-lessons", ["list_lessons"]),
    Mode("list_scenes", "--list-scenes", "--list-scenes", ["list_scenes"]),
    Mode("list_params", "--list-params", "--list-params [--scene NAME]", ["list_params"],
         takes=["lesson"]),
    Mode("precompile", "--precompile", "--precompile [--scene NAME]", ["precompile"]),
    Mode("bench_scaling", "--bench --scaling", "--bench --scaling [--json FILE]",
         ["bench", "scaling"], takes=["json"],
         refuses={"scene": "--bench --scaling runs its own cloths: leave out --scene"}),
    Mode("bench_scene", "--bench --scene NAME", "--bench --scene NAME [--frames N] [--json FILE] "
         "[--profile] [--as-app] [--compare-example]", ["bench", "scene"],
         takes=["frames", "json", "profile", "compare_example", "as_app"]),
    Mode("bench", "--bench (the study, no --scene)", "--bench [--quick] [--json FILE]", ["bench"],
         takes=["quick", "json"]),
    Mode("headless", "--headless", "--headless --scene NAME --frames N --out FILE.mp4|.gif",
         ["headless"], takes=["frames", "out", "export", "renderer", "replay", "lesson", "compare",
                              "plots"],
         needs={"out": "--headless needs --out FILE (.mp4 or .gif)"}),
    Mode("precompile_app", "--precompile-app", "", ["precompile_app"]),   # --precompile's child
    Mode("app", "the app", "[--scene NAME] [--lesson NAME] [--compare KEY=VALUE ...] [--plots] "
         "[--record-input FILE]", [], takes=["record_input", "lesson", "compare", "plots",
                                             "app_child"]),
)
MODE_FLAGS = {m.flag for m in MODES if m.flag}
# Options a mode takes that do not go together (one rule for the app and --headless)
APART = ({"compare", "lesson"}, {"replay", "record_input", "export"},
         "--compare and --lesson run in the app or with --headless --out FILE; they do not combine "
         "with --bench, --replay, --record-input or --export")
DEFAULTS = dict(scene="tear", set=[], arch="auto", renderer="auto", seed=0, compare=[])


def flag(dest):
    return "--" + dest.replace("_", "-")


def parse(argv):
    p = Parser(description="Tearcloth: tearable cloth simulation on Taichi", usage="\n".join(
        ["", *(f"  python main.py {m.usage}" for m in MODES if m.usage)]))

    def opt(group, name, help, **kw):
        """An option whose help says which modes take it (its default None: given or not)."""
        where = [m.label for m in MODES if name[2:].replace("-", "_") in m.takes and m.usage]
        group.add_argument(name, default=None, help=help + (f" [{', '.join(where)}]" if where
                                                            and help != argparse.SUPPRESS else ""), **kw)
    g = p.add_argument_group("options for every mode")
    opt(g, "--scene", "scene name (see --list-scenes; default tear)")
    opt(g, "--set", "override a scene parameter (repeatable; see --list-params)", action="append",
        metavar="KEY=VALUE")
    opt(g, "--stats", "write one row a frame to this file: JSON lines, or CSV for a .csv name")
    opt(g, "--arch", "cpu, gpu, cuda or vulkan (default: best)")
    opt(g, "--fps", "video frames a second (default: the scene's)", type=int)
    opt(g, "--width", "pixels (default 640, the app 1024)", type=int)
    opt(g, "--height", "pixels (default 480, the app 768)", type=int)
    opt(g, "--seed", "seed for anything random in a scene (default 0)", type=int)
    g = p.add_argument_group("the app (no mode flag) and --headless")
    opt(g, "--lesson", "run a lesson (see --list-lessons)")
    opt(g, "--compare", "a copy of the scene with these settings, side by side (repeatable)",
        action="append", metavar="KEY=VALUE[;KEY=VALUE]")
    opt(g, "--plots", "live plots (energy, max strain, torn) drawn into the frames (the app: key p)",
        action="store_true")
    opt(g, "--record-input", "save every input event with its frame, for --replay", metavar="FILE")
    opt(g, "--app-child", argparse.SUPPRESS, action="store_true")          # ui/background.py
    g = p.add_argument_group("--headless")
    opt(g, "--headless", "record to --out without a window", action="store_true")
    opt(g, "--out", "the video (.mp4 or .gif), or --plot's figure (.png or .svg)")
    opt(g, "--frames", "frames to record or time", type=int)
    opt(g, "--renderer", "ggui, software or auto (default)")
    opt(g, "--replay", "replay an input recording into the video", metavar="FILE")
    opt(g, "--export", "the cloth mesh each frame as PLY files and one animated USD", metavar="DIR")
    g = p.add_argument_group("--bench (see docs/performance.md)")
    opt(g, "--bench", "time the simulation", action="store_true")
    opt(g, "--quick", "the short study", action="store_true")
    opt(g, "--scaling", "cost against cloth size, memory, and what each feature costs",
        action="store_true")
    opt(g, "--json", "write the results as JSON")
    opt(g, "--profile", "also print Taichi's kernel profile of the timed frames", action="store_true")
    opt(g, "--compare-example", "also time Taichi's own cloth example (--scene drape)",
        action="store_true")
    opt(g, "--as-app", "also time the cloth as the window compiles it (wind and tearing in, for "
                       "their sliders)", action="store_true")
    g = p.add_argument_group("other modes")
    opt(g, "--list-scenes", "one line a scene", action="store_true")
    opt(g, "--list-params", "every --set key: unit, range, the scene's value (--scene NAME) and "
                            "meaning", action="store_true")
    opt(g, "--list-lessons", "one line a lesson", action="store_true")
    opt(g, "--plot", "a figure from --stats files (JSON lines or CSV) to --out FIG.png|.svg",
        nargs="+", metavar="STATS")
    opt(g, "--precompile", "compile what the app and --headless/--bench need for every scene (or "
                           "the --scene given) into Taichi's disk cache, with progress: before a "
                           "lesson", action="store_true")
    opt(g, "--precompile-app", argparse.SUPPRESS, action="store_true")
    a = p.parse_args(argv)
    given = {k for k, v in vars(a).items() if v is not None}
    for action in p._actions:
        if getattr(a, action.dest, 0) is None:
            setattr(a, action.dest, False if action.nargs == 0 else DEFAULTS.get(action.dest))
    a.set, a.compare = list(a.set), list(a.compare)             # (not DEFAULTS' own lists)
    check_mode(a, given)
    check_values(a)
    return a


def check_mode(a, given):
    """a.mode: the first mode whose flags are all given. Two modes' flags, an option the mode
    does not take, or one it needs missing or refuses: one line, exit 2."""
    flags = [flag(k) for k in sorted(MODE_FLAGS & given)]
    if len(flags) > 1:
        fail(f"{' and '.join(flags)} do not combine: each picks a mode (see --help)")
    mode = next(m for m in MODES if m.picked_by <= given)
    a.mode = mode.name
    for k in sorted(given - mode.picked_by - mode.takes - COMMON):
        where = [m.label for m in MODES if k in m.takes | m.picked_by and m.usage]
        fail(f"{flag(k)} does not go with {mode.label}"
             + (f": use it with {' or '.join(where)}" if where else ""))
    for k, why in mode.refuses.items():
        if k in given:
            fail(why)
    for k, why in mode.needs.items():
        if k not in given:
            fail(why)
    if APART[0] & given and APART[1] & given:
        fail(APART[2])
    a.precompile_scenes = ([a.scene] if "scene" in given else None) if a.precompile else None


def check_values(a):
    from cloth.runtime import ARCHES
    if a.plot is not None and not a.out.lower().endswith((".png", ".svg")):
        fail(f"--out {a.out}: a figure must end in .png or .svg")
    if a.arch not in ARCHES:
        fail(f"--arch {a.arch}: expected one of {', '.join(ARCHES[1:])}")
    if a.renderer not in ("auto", "ggui", "software"):
        fail(f"--renderer {a.renderer}: expected ggui, software or auto")
    if a.frames is not None and not 1 <= a.frames <= 1_000_000:
        fail(f"--frames {a.frames}: expected a whole number from 1 to 1000000")
    if a.fps is not None and not 1 <= a.fps <= 240:
        fail(f"--fps {a.fps}: expected 1 to 240")
    window = a.mode in ("app", "precompile_app")
    a.width = a.width or (1024 if window else 640)
    a.height = a.height or (768 if window else 480)
    for name in ("width", "height"):
        v = getattr(a, name)
        if not 16 <= v <= 8192:
            fail(f"--{name} {v}: expected 16 to 8192 pixels")
    if a.export and os.path.exists(a.export) and not os.path.isdir(a.export):
        fail(f"--export {a.export}: exists and is not a folder")
    if a.record_input and not os.path.isdir(os.path.dirname(os.path.abspath(a.record_input))):
        fail(f"--record-input {a.record_input}: its folder does not exist")
    if a.mode == "headless":
        if not a.out.lower().endswith((".mp4", ".gif")):
            fail(f"--out {a.out}: the file must end in .mp4 or .gif")
        if a.out.lower().endswith(".mp4") and (a.width % 2 or a.height % 2):
            fail("--width and --height must be even for MP4 (H.264 4:2:0)")
        folder = os.path.dirname(os.path.abspath(a.out))
        if not os.path.isdir(folder):
            fail(f"--out {a.out}: folder {folder} does not exist")
    for path in (a.stats, a.json):
        if path and not os.path.isdir(os.path.dirname(os.path.abspath(path))):
            fail(f"{path}: its folder does not exist")


def load_scene(a):
    import scenes
    from cloth import SceneError
    try:
        sc = scenes.load(a.scene)
        a.effective_sets = list(a.set) + ([f"fps={a.fps}"] if a.fps else [])
        if not a.effective_sets:
            return sc
        from cloth import stability
        ours = getattr(a, "lesson_sets", [])      # a lesson's values, then the user's
        sc, said = stability.fit_in_stages(sc, [ours, a.effective_sets[len(ours):]])
        for line in said:
            print(line, file=sys.stderr)
        if said:
            a.effective_sets.append(f"substeps={sc.substeps}")   # the app's resets and replays keep it
        return sc
    except SceneError as e:
        fail(str(e))


def load_lesson(a):
    """A lesson sets the scene, its values (before any --set), its copies (unless --compare
    names others), the frames and the live plots."""
    import lessons
    try:
        les = lessons.load(a.lesson)
    except lessons.LessonError as e:
        fail(str(e))
    a.scene = les.scene
    a.lesson_sets = list(les.sets)
    a.set = list(les.sets) + a.set
    a.compare = a.compare or list(les.compare)
    a.frames = a.frames or les.frames
    a.plots = a.plots or les.plots
    return les


def check_compare(a, sc):
    """Each --compare value as KEY=VALUE strings checked against the scene (before Taichi
    starts: a bad one is one line), in a.copy_sets."""
    from cloth import SceneError
    from ui.compare import parse
    try:
        a.copy_sets = parse(a.compare, sc) if a.compare else None
    except SceneError as e:
        fail(str(e))


def compare_copies(a, sc, interactive=False):
    """The --compare copies of the scene, or None."""
    if not a.copy_sets:
        return None
    import scenes
    from ui.compare import Copies
    return Copies(sc, a.copy_sets, seed=a.seed, interactive=interactive, loader=scenes.load)


def main(argv=None):
    """Every mode that runs one simulation reports an instability the same way: one line, exit
    code 1, no traceback (the headless recorder also keeps the video up to it)."""
    a = parse(sys.argv[1:] if argv is None else argv)
    a.argv = sys.argv[1:] if argv is None else None   # (ui/background.py repeats it)
    import cloth  # (quiet taichi start-up)
    from cloth.runtime import end_cleanly_on_sigterm, exit_code
    if argv is None:                # the command line, not a caller's process
        end_cleanly_on_sigterm()
    try:
        return exit_code(dispatch(a))
    except cloth.Unstable as e:
        print(f"main.py: {e}", file=sys.stderr)
        return 1


def dispatch(a):
    if a.mode == "plot":
        from ui.figures import FigureError, plot_stats
        try:
            print(f"wrote {plot_stats(a.plot, a.out)}", file=sys.stderr)
        except FigureError as e:
            fail(str(e))
        return 0
    if a.mode == "list_lessons":
        import lessons
        for les in lessons.all_lessons():
            print(f"{les.name:<17} {les.title}")
        return 0
    a.lesson_info = load_lesson(a) if a.lesson else None
    if a.mode == "list_scenes":
        import scenes
        for sc in scenes.all_scenes():
            print(f"{sc.name:<10} {sc.summary}")
        return 0
    replay = None
    if a.replay:
        replay = read_replay(a.replay)
        a.scene, a.set = replay[0].get("scene", a.scene), list(replay[0].get("sets", [])) + a.set
    sc = load_scene(a)
    check_compare(a, sc)
    if a.mode == "list_params":
        from cloth.scene import param_table
        print(f"--set KEY=VALUE for scene {sc.name} (another: --list-params --scene NAME)")
        print("\n".join(param_table(sc)))
        return 0
    if a.mode == "precompile":
        return precompile(a.precompile_scenes)
    if a.mode == "app" and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        fail("no display to open a window on: record with --headless --out FILE.mp4 "
             "(or run the app under Xvfb)")
    from cloth import grid, stability
    warning = stability.advice(grid.grid(sc), sc)
    if warning:
        print(warning, file=sys.stderr)
    from cloth.runtime import BackendUnavailable, init
    try:
        arch = init(a.arch, kernel_profiler=a.profile)
    except BackendUnavailable as e:
        fail(str(e))
    if a.mode == "bench_scaling":
        from bench.scaling import bench_scaling
        return bench_scaling(arch, json_path=a.json)
    if a.mode == "bench":
        from bench.study import bench_study
        os.makedirs("recordings", exist_ok=True)
        name = "work_precision_quick.png" if a.quick else "work_precision.png"
        return bench_study(quick=a.quick, json_path=a.json, plot_path=os.path.join("recordings", name))
    if a.mode == "bench_scene":
        from bench.scene import bench_scene
        return bench_scene(sc, arch, frames=a.frames or 60, json_path=a.json,
                           compare_example=a.compare_example, seed=a.seed, profile=a.profile,
                           as_app=a.as_app)
    if a.mode == "headless":
        return run_headless(a, sc, replay)
    from ui import app
    if a.mode == "precompile_app":
        return app.precompile(sc, a)
    return app.run(sc, a, a.effective_sets, copies=compare_copies(a, sc, interactive=True))


def precompile(names=None):
    """Each scene as the app starts it and as --headless and --bench start it, each in a fresh
    process (Taichi's cache keys hold the fields' ids, which count up in a process: a scene
    compiled after another would be filed under keys no start looks for). 1 if one failed."""
    import subprocess
    import tempfile
    import time

    import scenes
    from cloth.runtime import PREFIX, cache_folder, say
    names = names or list(scenes.ORDER)
    me, failed = [sys.executable, os.path.abspath(__file__)], []
    with tempfile.TemporaryDirectory(prefix="tearcloth-precompile-") as tmp:
        env = dict(os.environ)
        if not env.get("XDG_RUNTIME_DIR"):                  # GGUI's offscreen window wants one
            env["XDG_RUNTIME_DIR"] = tmp                    # (mkdtemp's folder is private)
        jobs = [(name, what, args) for name in names for what, args in (
            ("the app", ["--scene", name, "--precompile-app"]),
            ("--headless and --bench", ["--headless", "--scene", name, "--frames", "2", "--out",
                                        os.path.join(tmp, "x.mp4")]))]
        t_all = time.perf_counter()
        for k, (name, what, args) in enumerate(jobs, 1):
            say(f"precompile {k}/{len(jobs)}: the {name} scene for {what}")
            t0 = time.perf_counter()
            child = subprocess.Popen(me + args, env=env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
            last = "no message"
            for line in child.stderr:                   # the child's own progress, as it comes
                line = line.replace("\r", "\n").strip().splitlines()[-1:] or [""]
                if line[0].startswith(PREFIX):
                    say("  " + line[0][len(PREFIX):].strip())
                elif line[0]:
                    last = line[0]
            if child.wait():
                say(f"  failed (exit code {child.returncode}): {last}")
                failed.append(name)
            else:
                say(f"  done in {time.perf_counter() - t0:.0f} s")
        say(f"precompiled {len(jobs) - len(failed)} of {len(jobs)} in "
            f"{time.perf_counter() - t_all:.0f} s, into {cache_folder()}")
    if failed:
        print(f"main.py: precompiling failed for {', '.join(dict.fromkeys(failed))}", file=sys.stderr)
        return 1
    return 0


def run_headless(a, sc, replay=None):
    from cloth import Cloth
    from ui import record, render
    frames = a.frames or 120
    copies = compare_copies(a, sc)
    if copies:
        from ui.compare import CopiesDriver
        driver = CopiesDriver(copies)
    elif replay:
        import scenes
        from cloth.session import Session
        head, events = replay
        sess = Session(sc, seed=head.get("seed", 0), interactive=head.get("interactive", True),
                       loader=scenes.load)
        driver = record.ReplayDriver(sess, events)
        frames = a.frames or head.get("frames", 0) + 1
    else:
        driver = record.ScriptDriver(Cloth(sc, seed=a.seed))
    said = []

    def make_view(cloth):
        """A Frame and renderer for this cloth (again after a replayed reset or scene switch,
        in the same GGUI window); the log names the renderer once."""
        if copies:
            from ui.compare import CompareFrame
            fr = CompareFrame(copies)
        else:
            fr = render.Frame(cloth)
        try:
            r = render.make_renderer(fr, a.width, a.height, a.renderer,
                                     log=open(os.devnull, "w") if said else sys.stderr,
                                     previous=said[-1] if said else None)
        except render.RendererUnavailable as e:
            fail(str(e))
        said.append(r)
        return fr, r
    export = None
    if a.export:
        from ui.export import MeshExporter
        os.makedirs(a.export, exist_ok=True)
        export = MeshExporter(a.export, a.fps or sc.fps)
    overlay, camera = None, render.make_camera(sc)
    les = a.lesson_info
    if a.plots or les or copies:
        from ui.overlay import Overlay
        overlay = Overlay(copies=len(copies.sessions) if copies else 1, plots=a.plots,
                          title=les and les.title, look_for=les and les.look_for,
                          labels=copies and [f"{k + 1}: {t}" for k, t in enumerate(copies.labels)])
    if copies:
        from ui.compare import widen
        overlay.alarms = copies.frozen
        widen(camera, sc, copies, a.width / a.height)
    return record.record(driver, make_view, camera, frames, a.out,
                         a.fps or sc.fps, a.stats, export=export, overlay=overlay)


def read_replay(path):
    from cloth import SceneError
    from cloth.session import Session
    try:
        return Session.read(path)
    except SceneError as e:
        fail(str(e))


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        runtime = sys.modules.get("cloth.runtime")      # loaded once the command line is good
        sys.exit(runtime.exit_code(130) if runtime else 130)
