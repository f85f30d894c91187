"""The command-line contract: clear one-line errors with exit 2, exit 1 on instability with
the video kept, exit 130 on Ctrl-C with the video kept, and the bench's JSON."""
import json
import os
import signal
import subprocess
import sys
import time

import imageio.v2 as imageio
import pytest

from conftest import ROOT

BAD = [
    (["--scene", "nope"], "unknown scene"),
    (["--set", "bogus=1"], "unknown parameter 'bogus'"),
    (["--set", "ks=abc"], "ks=abc"),
    (["--set", "n=1"], "n=1"),
    (["--set", "dt=-1"], "dt=-1.0"),
    (["--set", "integrator=rk4"], "integrator"),
    (["--set", "wind=1,2"], "wind=1,2"),
    (["--set", "novalue"], "KEY=VALUE"),
    (["--frames", "0", "--headless", "--out", "x.mp4"], "--frames 0"),
    (["--frames", "ten"], "--frames"),
    (["--headless"], "--out"),
    (["--headless", "--out", "x.avi"], ".mp4 or .gif"),
    (["--headless", "--out", "/no/such/folder/x.mp4"], "does not exist"),
    (["--arch", "tpu"], "--arch tpu"),
    (["--renderer", "opengl"], "--renderer"),
    (["--width", "7"], "--width 7"),
    (["--headless", "--out", "x.mp4", "--width", "161"], "even"),
    (["--no-such-flag"], "unrecognized"),
    (["--replay", "x.jsonl"], "--headless"),
    (["--headless", "--out", "x.mp4", "--replay", "/no/such/input.jsonl"], "cannot read"),
    (["--headless", "--out", "x.mp4", "--replay", "README.md"], "not an input recording"),
    (["--headless", "--out", "x.mp4", "--record-input", "in.jsonl"], "--record-input"),
    (["--export", "meshes"], "--export"),
    (["--bench", "--as-app"], "--as-app"),
    (["--headless", "--out", "x.mp4", "--export", "README.md"], "not a folder"),
    # main.MODES: one mode a command line, and each option with a mode that takes it
    (["--bench", "--headless", "--out", "x.mp4"], "--bench and --headless do not combine"),
    (["--list-scenes", "--plot", "a.jsonl", "--out", "f.png"], "do not combine"),
    (["--bench", "--scene", "tear", "--quick"], "--quick does not go with --bench --scene NAME"),
    (["--list-scenes", "--frames", "3"], "--frames does not go with --list-scenes"),
    (["--scaling"], "use it with --bench --scaling"),
    (["--bench", "--scaling", "--scene", "tear"], "leave out --scene"),
    (["--headless", "--out", "x.mp4", "--lesson", "super_elastic", "--replay", "in.jsonl"],
     "do not combine with --bench, --replay"),
]

# Every command line the README, docs/ and the contract (../shared/DESIGN.md) give, and the mode
# main.MODES picks for it
DOCUMENTED = [
    ("", "app"), ("--scene rip", "app"), ("--lesson euler_blowup", "app"),
    ("--scene tear --stats s.jsonl --record-input in.jsonl", "app"),
    ("--list-scenes", "list_scenes"), ("--list-lessons", "list_lessons"),
    ("--list-params", "list_params"), ("--list-params --scene drape", "list_params"),
    ("--headless --scene drape --frames 60 --out d.mp4", "headless"),
    ("--headless --scene tear --frames 240 --out t.gif --width 320 --height 240", "headless"),
    ("--headless --lesson break_vs_split --width 960 --height 440 --out t.mp4 --stats t.jsonl",
     "headless"),
    ("--headless --replay in.jsonl --out v.mp4", "headless"),
    ("--headless --scene hanging --compare integrator=explicit_euler "
     "--compare integrator=symplectic_euler --plots --out cmp.mp4", "headless"),
    ("--headless --scene tear --frames 120 --out t.mp4 --export mesh_dir", "headless"),
    ("--bench", "bench"), ("--bench --quick --json b.json", "bench"),
    ("--bench --scene tear --set n=128", "bench_scene"),
    ("--bench --scene drape --frames 60 --compare-example", "bench_scene"),
    ("--bench --scene drape --profile", "bench_scene"), ("--bench --scene fold --as-app", "bench_scene"),
    ("--bench --scaling --json s.json", "bench_scaling"), ("--bench --scaling --arch cuda", "bench_scaling"),
    ("--plot a.jsonl b.jsonl --out f.png", "plot"),
    ("--precompile", "precompile"), ("--precompile --scene rip", "precompile"),
]


@pytest.mark.parametrize("line,mode", DOCUMENTED, ids=[line or "(none)" for line, _ in DOCUMENTED])
def test_every_documented_command_line_picks_its_mode(line, mode, tmp_path, monkeypatch):
    import main
    monkeypatch.chdir(tmp_path)
    assert main.parse(line.split()).mode == mode


@pytest.mark.parametrize("args,needle", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_and_exit_2(run_main, args, needle):
    r = run_main(*args)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert needle in lines[0] and "Traceback" not in r.stderr


def test_the_app_without_a_display_says_so_in_one_line(run_main):
    r = run_main("--scene", "hanging", env={"DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("main.py")]
    assert len(lines) == 1 and "no display" in lines[0] and "Traceback" not in r.stderr


def test_list_scenes(run_main):
    r = run_main("--list-scenes")
    assert r.returncode == 0
    names = [line.split()[0] for line in r.stdout.splitlines()]
    assert names == ["tear", "hanging", "drape", "flag", "rip", "fold", "flap", "fray"]
    assert all(len(line.split(None, 1)) == 2 for line in r.stdout.splitlines())


def test_list_params_gives_unit_range_value_and_meaning(run_main):
    from cloth.scene import PARAMS
    r = run_main("--list-params", "--scene", "drape")
    assert r.returncode == 0
    rows = {line.split()[0]: line.split() for line in r.stdout.splitlines()[2:]}
    assert set(rows) == set(PARAMS)
    assert rows["ks"][1:4] == ["N", "[0,", "1e+12]"] and rows["ks"][4] == "30000"
    assert rows["drag"][1] == "1/s"                   # drape's drag is linear
    assert rows["n"][1] == "-" and rows["n"][4] == "128" and "particles" in " ".join(rows["n"])


def test_the_parameters_doc_names_every_set_key_and_no_other():
    # cloth/scene.py declares each key once (its Scene field); docs/parameters.md explains them
    import re
    from cloth.scene import PARAMS
    text = open(os.path.join(ROOT, "docs", "parameters.md")).read()
    table = text.split("## The `--set` keys", 1)[1].split("\n## ", 1)[0]
    keys = {k for row in table.splitlines() if row.startswith("| `")
            for k in re.findall(r"`(\w+)`", row.split("|")[1])}
    assert keys == set(PARAMS), (keys - set(PARAMS), set(PARAMS) - keys)


def test_a_benchmark_that_blows_up_is_one_line_and_exit_1(run_main):
    r = run_main("--bench", "--scene", "hanging", "--set", "dt=0.05", "--set", "substeps=1",
                 "--frames", "10")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("main.py")]
    assert len(lines) == 1 and "unstable" in lines[0] and "at frame" in lines[0]


def test_a_tool_that_blows_up_is_one_line_and_exit_1(capsys, monkeypatch):
    from bench.common import run_tool
    from cloth import Unstable, runtime
    import scenes
    monkeypatch.setattr(runtime, "init", lambda *a, **k: "x64")     # Taichi runs already

    def boom():
        raise Unstable(3, 7, scenes.load("hanging"))
    with pytest.raises(SystemExit) as e:
        run_tool(boom)
    assert e.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unstable" in err[0] and "at frame 3" in err[0]


def test_instability_exits_1_names_the_frame_and_keeps_the_video(run_main, tmp_path):
    out = tmp_path / "boom.mp4"
    r = run_main("--headless", "--scene", "hanging", "--set", "integrator=explicit_euler",
                 "--set", "strain_limit=0", "--set", "substeps=4", "--frames", "200",
                 "--out", str(out), "--width", "96", "--height", "64")
    assert r.returncode == 1
    assert "warning: dt=" in r.stderr                 # predicted before simulating
    assert "unstable: non-finite state" in r.stderr and "Traceback" not in r.stderr
    frame = int(r.stderr.split("at frame ")[1].split()[0])
    assert len(imageio.mimread(out)) == frame          # every frame before it is kept


def test_ctrl_c_keeps_a_playable_video(tmp_path):
    out, stats = tmp_path / "cut.mp4", tmp_path / "s.jsonl"
    # a runner started in the background ignores Ctrl-C, and so would the child (by design:
    # see the next test); a terminal's user does not. A handled signal is default after exec.
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        p = subprocess.Popen([sys.executable, os.path.join(ROOT, "main.py"), "--headless",
                              "--scene", "hanging", "--frames", "5000", "--out", str(out),
                              "--width", "96", "--height", "64", "--stats", str(stats)],
                             stderr=subprocess.PIPE, text=True, cwd=ROOT)
    finally:
        signal.signal(signal.SIGINT, inherited)
    deadline = time.time() + 120
    while time.time() < deadline and (not stats.exists() or len(stats.read_text().splitlines()) < 5):
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    n = len(imageio.mimread(out))
    rows = len(stats.read_text().splitlines())
    assert n >= 5 and rows <= n <= rows + 1      # the signal may land between the two writes


def test_ctrl_c_in_the_middle_of_a_frame_write_lets_the_write_finish():
    # imageio kills ffmpeg when the KeyboardInterrupt lands inside its write (the MP4 then has
    # no index, and every frame is lost): the recorder lets the write end, then stops
    import threading
    from ui import record
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach only the main thread")
    done = []

    class Writer:
        def append_data(self, image):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)            # without the guard the interrupt lands here
            done.append(image)
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)   # as in a terminal
    try:
        with pytest.raises(KeyboardInterrupt):
            record.append_frame(Writer(), "frame")
        assert done == ["frame"]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        # where Ctrl-C is ignored (a job started in the background), the write stays uninterrupted
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        record.append_frame(Writer(), "again")
        assert done == ["frame", "again"] and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, inherited)


def test_sigterm_in_the_middle_of_a_frame_write_lets_the_write_finish():
    # main.py turns SIGTERM into Ctrl-C's KeyboardInterrupt (exit code 143): held back as Ctrl-C
    # is, even where Ctrl-C itself is ignored (a job started in the background)
    import threading
    from cloth import runtime
    from ui import record
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach only the main thread")
    done = []

    class Writer:
        def append_data(self, image):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            done.append(image)
    inherited = signal.getsignal(signal.SIGTERM), signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        runtime.end_cleanly_on_sigterm()
        with pytest.raises(KeyboardInterrupt):
            record.append_frame(Writer(), "frame")
        assert done == ["frame"] and runtime.exit_code(130) == 143 and runtime.exit_code(0) == 0
    finally:
        signal.signal(signal.SIGTERM, inherited[0])
        signal.signal(signal.SIGINT, inherited[1])
        runtime._terminated.clear()


def test_bench_scene_writes_the_contract_json(run_main, tmp_path):
    path = tmp_path / "b.json"
    r = run_main("--bench", "--scene", "hanging", "--frames", "5", "--json", str(path))
    assert r.returncode == 0, r.stderr
    row = json.loads(path.read_text())
    for key in ("scene", "integrator", "arch", "n", "substeps_per_frame", "ms_per_frame"):
        assert key in row
    assert row["scene"] == "hanging" and row["ms_per_frame"] > 0 and row["n"] == 24
    assert "ms per frame" in r.stdout


def test_set_overrides_reach_the_simulation(run_main, tmp_path):
    stats = tmp_path / "s.jsonl"
    r = run_main("--headless", "--scene", "hanging", "--set", "n=10", "--set", "substeps=8",
                 "--frames", "3", "--out", str(tmp_path / "a.gif"), "--width", "64",
                 "--height", "48", "--stats", str(stats))
    assert r.returncode == 0, r.stderr
    rows = [json.loads(x) for x in stats.read_text().splitlines()]
    assert rows[0]["particles"] == 100
    assert rows[-1]["t"] == pytest.approx(2 / 60)      # substeps=8 derives dt = 1/480
    assert rows[-1]["substeps"] == 8 and rows[-1]["dt"] == pytest.approx(1 / 480)


def test_a_substeps_override_changes_the_motion(run_main, tmp_path):
    # two substeps a frame put hanging's symplectic Euler past its limit (1/1250 s): reported
    out = tmp_path / "a.gif"
    base = ["--headless", "--scene", "hanging", "--frames", "20", "--out", str(out),
            "--width", "64", "--height", "48"]
    assert run_main(*base).returncode == 0
    r = run_main(*base, "--set", "substeps=2")
    assert r.returncode == 1 and "unstable" in r.stderr and "substeps=2" in r.stderr


@pytest.mark.parametrize("args,needle", [(["--rip", "16", "--set", "bogus=1"], "unknown parameter 'bogus'"),
                                         (["--set", "n=16"], "--set goes with --rip")])
def test_the_tearing_bench_refuses_bad_input_in_one_line(args, needle):
    r = subprocess.run([sys.executable, "-m", "bench.tearing", *args], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith(("taichi:", "[Taichi]"))]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr


def test_the_tearing_bench_times_a_rip_that_cannot_tear():
    # tear_strain=0 builds the scene without a tear model: the rip is the sheet stretching
    # (docs/performance.md's way to time the frame kernel alone), reported with 0 breaks, not a traceback
    r = subprocess.run([sys.executable, "-m", "bench.tearing", "--rip", "16", "--set",
                        "integrator=xpbd", "substeps=20", "tear_strain=0"], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert "rip frames (t = 0.3-1.8 s, 91)" in r.stdout and "; 0 breaks, torn length 0.00 m" in r.stdout
