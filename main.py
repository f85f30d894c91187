"""Tearcloth: a real-time, tearable cloth simulator on Taichi.

    python main.py                                  the app (GGUI window), scene "tear"
    python main.py --list-scenes
    python main.py --list-params [--scene NAME]
    python main.py --headless --scene NAME --frames N --out FILE.mp4|.gif
    python main.py --bench --scene NAME [--frames N] [--json FILE]
    python main.py --plot STATS.jsonl [STATS2.jsonl ...] --out FIG.png|.svg
    python main.py --list-lessons;  python main.py [--headless ...] --lesson NAME
    python main.py [--headless ...] --compare KEY=VALUE[;KEY=VALUE] --compare ...
    python main.py --precompile [--scene NAME]      compile every scene (or one) ahead, into the cache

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


def parse(argv):
    p = Parser(description="Tearcloth: tearable cloth simulation on Taichi")
    p.add_argument("--scene", default="tear", help="scene name (see --list-scenes)")
    p.add_argument("--list-scenes", action="store_true", help="one line a scene")
    p.add_argument("--list-params", action="store_true",
                   help="every --set key: unit, range, the scene's value (--scene NAME) and meaning")
    p.add_argument("--headless", action="store_true", help="record to --out without a window")
    p.add_argument("--frames", type=int, help="frames to record or time")
    p.add_argument("--out", help="video file (.mp4 or .gif) for --headless")
    p.add_argument("--bench", action="store_true", help="time the simulation (see docs/performance.md)")
    p.add_argument("--quick", action="store_true", help="with --bench: the short study")
    p.add_argument("--profile", action="store_true",
                   help="with --bench --scene: also print Taichi's kernel profile of the timed frames")
    p.add_argument("--scaling", action="store_true",
                   help="with --bench: cost against cloth size, memory, and what each feature costs")
    p.add_argument("--json", help="with --bench: write the results as JSON")
    p.add_argument("--compare-example", action="store_true",
                   help="with --bench --scene drape: also time Taichi's own cloth example")
    p.add_argument("--as-app", action="store_true",
                   help="with --bench --scene: also time the cloth as the window compiles it "
                        "(wind and tearing in, for their sliders)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene parameter (repeatable)")
    p.add_argument("--stats", help="write one row a frame to this file: JSON lines, or CSV for a .csv name")
    p.add_argument("--export", metavar="DIR",
                   help="with --headless: the cloth mesh each frame as PLY files and one animated USD")
    p.add_argument("--arch", default="auto", help="cpu, gpu, cuda or vulkan (default: best)")
    p.add_argument("--renderer", default="auto", help="ggui, software or auto")
    p.add_argument("--fps", type=int, help="video frames a second (default: the scene's)")
    p.add_argument("--width", type=int, help="pixels (default 640, the app 1024)")
    p.add_argument("--height", type=int, help="pixels (default 480, the app 768)")
    p.add_argument("--seed", type=int, default=0, help="seed for anything random in a scene")
    p.add_argument("--record-input", metavar="FILE",
                   help="the app: save every input event with its frame, for --replay")
    p.add_argument("--replay", metavar="FILE",
                   help="with --headless: replay an input recording into the video")
    p.add_argument("--lesson", help="run a lesson (see --list-lessons), in the app or --headless")
    p.add_argument("--list-lessons", action="store_true", help="one line a lesson")
    p.add_argument("--compare", action="append", default=[], metavar="KEY=VALUE[;KEY=VALUE]",
                   help="a copy of the scene with these settings, side by side (repeatable)")
    p.add_argument("--plots", action="store_true",
                   help="live plots (energy, max strain, torn) drawn into the frames (the app: key p)")
    p.add_argument("--plot", nargs="+", metavar="STATS",
                   help="a figure from --stats files (JSON lines or CSV) to --out FIG.png|.svg")
    p.add_argument("--precompile", action="store_true",
                   help="compile what the app and --headless/--bench need for every scene (or the "
                        "--scene given) into Taichi's disk cache, with progress: before a lesson")
    p.add_argument("--precompile-app", action="store_true", help=argparse.SUPPRESS)  # its child
    p.add_argument("--app-child", action="store_true", help=argparse.SUPPRESS)  # ui/background.py
    a = p.parse_args(argv)
    given = sys.argv if argv is None else argv
    if a.precompile and (a.headless or a.bench or a.plot is not None or a.compare or a.lesson
                         or a.replay or a.record_input):
        fail("--precompile compiles the scenes as they start: use it alone, or with --scene NAME")
    a.precompile_scenes = ([a.scene] if "--scene" in given else None) if a.precompile else None
    if a.plot is not None:
        if not a.out:
            fail("--plot needs --out FIG.png or FIG.svg")
        if not a.out.lower().endswith((".png", ".svg")):
            fail(f"--out {a.out}: a figure must end in .png or .svg")
    from cloth.runtime import ARCHES
    if a.arch not in ARCHES:
        fail(f"--arch {a.arch}: expected one of {', '.join(ARCHES[1:])}")
    if a.renderer not in ("auto", "ggui", "software"):
        fail(f"--renderer {a.renderer}: expected ggui, software or auto")
    if a.frames is not None and not 1 <= a.frames <= 1_000_000:
        fail(f"--frames {a.frames}: expected a whole number from 1 to 1000000")
    if a.fps is not None and not 1 <= a.fps <= 240:
        fail(f"--fps {a.fps}: expected 1 to 240")
    window = not (a.headless or a.bench or a.list_scenes or a.list_params or a.list_lessons
                  or a.plot is not None)
    a.width = a.width or (1024 if window else 640)
    a.height = a.height or (768 if window else 480)
    for name in ("width", "height"):
        v = getattr(a, name)
        if not 16 <= v <= 8192:
            fail(f"--{name} {v}: expected 16 to 8192 pixels")
    if a.profile and not (a.bench and "--scene" in (sys.argv if argv is None else argv)):
        fail("--profile profiles one scene's simulation: use it as --bench --scene NAME --profile")
    if a.as_app and not (a.bench and "--scene" in (sys.argv if argv is None else argv)):
        fail("--as-app times one scene as the window builds it: use it as --bench --scene NAME --as-app")
    if a.scaling and not a.bench:
        fail("--scaling is a benchmark: use it as --bench --scaling")
    if a.scaling and "--scene" in (sys.argv if argv is None else argv):
        fail("--bench --scaling runs its own cloths: leave out --scene")
    if a.replay and not a.headless:
        fail("--replay plays a recording into a video: add --headless --out FILE")
    if a.export and not a.headless:
        fail("--export writes the meshes of a recording: use it with --headless --out FILE")
    if a.export and os.path.exists(a.export) and not os.path.isdir(a.export):
        fail(f"--export {a.export}: exists and is not a folder")
    if a.record_input and (a.headless or a.bench):
        fail("--record-input records the app's input: use it without --headless or --bench")
    if a.record_input and not os.path.isdir(os.path.dirname(os.path.abspath(a.record_input))):
        fail(f"--record-input {a.record_input}: its folder does not exist")
    if (a.compare or a.lesson) and (a.bench or a.replay or a.record_input or a.export):
        fail("--compare and --lesson run in the app or with --headless --out FILE; they do not "
             "combine with --bench, --replay, --record-input or --export")
    if a.headless:
        if not a.out:
            fail("--headless needs --out FILE (.mp4 or .gif)")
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
    return a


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
        return exit_code(dispatch(a, argv))
    except cloth.Unstable as e:
        print(f"main.py: {e}", file=sys.stderr)
        return 1


def dispatch(a, argv):
    if a.plot is not None:
        from ui.figures import FigureError, plot_stats
        try:
            print(f"wrote {plot_stats(a.plot, a.out)}", file=sys.stderr)
        except FigureError as e:
            fail(str(e))
        return 0
    if a.list_lessons:
        import lessons
        for les in lessons.all_lessons():
            print(f"{les.name:<17} {les.title}")
        return 0
    a.lesson_info = load_lesson(a) if a.lesson else None
    if a.list_scenes:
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
    if a.list_params:
        from cloth.scene import param_table
        print(f"--set KEY=VALUE for scene {sc.name} (another: --list-params --scene NAME)")
        print("\n".join(param_table(sc)))
        return 0
    if a.precompile:
        return precompile(a.precompile_scenes)
    if not (a.headless or a.bench or a.precompile_app) and sys.platform.startswith("linux") and not (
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
    if a.bench:
        if a.scaling:
            from bench.scaling import bench_scaling
            return bench_scaling(arch, json_path=a.json)
        if "--scene" not in (sys.argv if argv is None else argv):
            from bench.study import bench_study
            os.makedirs("recordings", exist_ok=True)
            name = "work_precision_quick.png" if a.quick else "work_precision.png"
            return bench_study(quick=a.quick, json_path=a.json,
                               plot_path=os.path.join("recordings", name))
        from bench.scene import bench_scene
        return bench_scene(sc, arch, frames=a.frames or 60, json_path=a.json,
                           compare_example=a.compare_example, seed=a.seed, profile=a.profile,
                           as_app=a.as_app)
    if a.headless:
        return run_headless(a, sc, replay)
    from ui import app
    if a.precompile_app:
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
