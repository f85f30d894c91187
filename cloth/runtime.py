"""Taichi start-up: pick the backend once per process, keep the compiled kernels on disk, and
say on stderr what compiles and for how long."""
import contextlib
import io
import json
import os
import sys
import textwrap
import time

import taichi as ti

ARCHES = ("auto", "cpu", "gpu", "cuda", "vulkan")


class BackendUnavailable(RuntimeError):
    pass


def own_attributes_first(cls):
    """For a @ti.data_oriented class (apply above it): Taichi's data-oriented lookup costs
    about 1.5 us an attribute read, and the tear path reads its numpy mirrors hundreds of times
    a break. The instance's own attributes are read directly; kernels and properties (class
    attributes) still go through Taichi's lookup, and so do plain methods the first time: a
    name found to be a plain method of the instance's class (by that class's own MRO) is read
    directly after that (a split calls its helpers thousands of times a tear event: about a
    tenth of the event went to Taichi's lookup)."""
    taichi_lookup = cls.__getattribute__
    plain = set()       # (class, name): a plain method of that class, neither kernel nor property

    def lookup(self, name):
        own = object.__getattribute__(self, "__dict__")
        if name in own:
            return own[name]
        key = (type(self), name)
        if key in plain:
            return object.__getattribute__(self, name)
        value = taichi_lookup(self, name)
        if _plain_method(type(self), name):
            plain.add(key)
        return value
    cls.__getattribute__ = lookup
    return cls


def _plain_method(cls, name):
    """A function (or static method) of cls or its bases that Taichi's lookup passes through
    unchanged: not a kernel, not a property, not a Taichi function."""
    for klass in cls.__mro__:
        if name in vars(klass):
            value = vars(klass)[name]
            if isinstance(value, staticmethod):
                value = value.__func__
            return (callable(value) and not isinstance(value, (property, type))
                    and not hasattr(value, "_is_wrapped_kernel")
                    and not hasattr(value, "_is_taichi_function"))
    return False


def init(arch="auto", log=sys.stderr, **kw):
    """'auto' takes CUDA where a device answers, else the CPU (Vulkan on a software driver
    would be slower than the CPU backend). An explicit choice that cannot start is an error."""
    # Taichi's default of 100 MB with least-recently-used eviction drops kernels of one scene
    # while another compiles (the suite's 1 GiB, tests/conftest.py; an i32 of bytes)
    os.environ.setdefault("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", str(1 << 30))
    want = {"cpu": [ti.cpu], "gpu": [ti.gpu], "cuda": [ti.cuda], "vulkan": [ti.vulkan],
            "auto": [ti.cuda, ti.cpu] if _has_cuda_driver() else [ti.cpu]}[arch]
    for a in want:
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                # cfg_optimization: Taichi's own store forwarding over a kernel's control-flow
                # graph grows faster than linearly with a kernel's size and made most of a
                # whole-frame kernel's compile time (tear scene: 32 s -> 12 s without it);
                # LLVM does the same forwarding after it, so frame times do not change
                ti.init(arch=a, enable_fallback=False, log_level=ti.WARN,
                        **{"cfg_optimization": False, **kw})
        except Exception:   # noqa: BLE001 - taichi raises several kinds when a device is missing
            continue
        name = ti.lang.impl.current_cfg().arch.name
        print(f"taichi: arch={name}", file=log)
        _watch_compiles()
        _quick_source_lines()
        return name
    raise BackendUnavailable(f"--arch {arch}: that backend is not available on this machine")


def cache_folder():
    """Where Taichi keeps compiled kernels: TI_OFFLINE_CACHE_FILE_PATH, else its default."""
    return os.environ.get("TI_OFFLINE_CACHE_FILE_PATH") or os.path.join(
        os.path.expanduser("~"), ".cache", "taichi", "ticache")


# ------------------------------------------------------------------ compile progress
PREFIX = "tearcloth:"           # every progress line starts so (README, docs/performance.md: start-up)
SLOW = 0.5                      # a first launch this long (s) gets a progress line of its own
_compile = {"seconds": 0.0, "kernels": 0, "active": []}


class QuickWrapper(textwrap.TextWrapper):
    """TextWrapper.wrap for a line that needs no wrapping: [the line without its trailing
    spaces] ([] if only spaces), as TextWrapper gives it; anything else goes to TextWrapper.
    Taichi's AST builder writes every node's source line and caret marks, wrapped to 80
    columns, as that node's debug text before it builds the node (ASTTransformerContext.
    get_pos_info, two wraps a line): a fifth of a cloth's build on a warm cache went to
    textwrap (cProfile, the rip scene at 64 x 64). The text is the same, and it is not part
    of a kernel's cache key, so the cache still hits (tests/test_startup.py)."""

    def wrap(self, text):
        if (len(text) <= self.width and text.isascii() and text.isprintable()
                and self.drop_whitespace and not (self.initial_indent or self.fix_sentence_endings)):
            text = text.rstrip(" ")
            return [text] if text else []
        return super().wrap(text)


def _quick_source_lines():
    from taichi.lang.ast import ast_transformer_utils
    ast_transformer_utils.TextWrapper = QuickWrapper


def _watch_compiles():
    """Time each kernel's first launch (Taichi compiles there, or loads it from its disk cache
    and runs LLVM again: it prints nothing meanwhile). Kernel.launch_kernel is the one place
    every kernel passes through; a later launch costs a set lookup."""
    from taichi.lang.kernel_impl import Kernel
    if getattr(Kernel.launch_kernel, "_timed", False):
        return
    launch, seen = Kernel.launch_kernel, set()

    def timed(self, t_kernel, *args):
        # a kernel marked skips_taichi_cse gets its compile level at every launch: the ids of
        # the kernels ti.reset() frees come back, so `seen` may take a new one for an old one
        if getattr(self.func, "_cse_by_owner", False):
            with _compile_level(self, args):
                return first_timed(self, t_kernel, args)
        return first_timed(self, t_kernel, args)

    def first_timed(self, t_kernel, args):
        key = id(t_kernel)
        if key in seen:
            return launch(self, t_kernel, *args)
        seen.add(key)
        t0 = time.perf_counter()
        try:
            return launch(self, t_kernel, *args)
        finally:
            dt = time.perf_counter() - t0
            _compile["seconds"] += dt
            _compile["kernels"] += 1
            if dt > SLOW and _compile["active"]:
                _compile["active"][-1].compiled(self.func.__name__, dt)
    timed._timed = True
    Kernel.launch_kernel = timed


# bench.startup --cse: "1" keeps the pass on every marked kernel, "0" skips it on every one
FORCE_CSE = os.environ.get("TEARCLOTH_TAICHI_CSE")


def skips_taichi_cse(func):
    """Below @ti.kernel on a data-oriented class's kernel: where its owner's `skip_taichi_cse`
    is true at the kernel's first launch, Taichi compiles it without its whole-kernel
    common-subexpression pass (`opt_level` 0 for that compile only; LLVM's own CSE and
    optimisation still run). That pass grows faster than linearly with a kernel's size and was
    most of a cold compile of the lanes' frame (`python -m bench.startup --cse` times both;
    docs/performance.md, start-up)."""
    func._cse_by_owner = True
    return func


@contextlib.contextmanager
def _compile_level(kernel, args):
    """The compile config's opt_level while a marked kernel launches (its first launch compiles
    it and keys it in Taichi's caches; later launches reuse that key)."""
    cfg = ti.lang.impl.current_cfg()
    level = cfg.opt_level
    skip = getattr(kernel.func, "_cse_by_owner", False) and args and (
        getattr(args[0], "skip_taichi_cse", False) if FORCE_CSE is None else FORCE_CSE == "0")
    try:
        if skip:
            cfg.opt_level = 0
        if args:        # kept on the owner: an id() outlives its object
            args[0].__dict__.setdefault("_compile_levels", {}).setdefault(
                kernel.func.__name__, set()).add(cfg.opt_level)
        yield
    finally:
        cfg.opt_level = level


def compile_levels(owner, name):
    """The opt_levels the owner's kernel `name` launched at (each launch of a kernel marked
    skips_taichi_cse; its first compiled it at that level)."""
    return set(getattr(owner, "__dict__", {}).get("_compile_levels", {}).get(name, ()))


def say(text, log=None):
    """One progress line on stderr, starting with PREFIX. On a terminal it first clears the
    line a progress bar may hold (ui.record.Progress redraws it); elsewhere it is a plain line."""
    log = log if log is not None else sys.stderr
    clear = "\r\x1b[K" if getattr(log, "isatty", lambda: False)() else ""
    print(f"{clear}{PREFIX} {text}", file=log, flush=True)


def kernels(n):
    return f"{n} kernel" + ("" if n == 1 else "s")


class Compiling:
    """`with Compiling(what, key):` around the code whose first run compiles a set of kernels
    (a cloth's first frame, say): a line before, with how long the same set took last time on
    this machine (cold: compiled; warm: loaded from the disk cache and run through LLVM again),
    a line for each kernel that takes over SLOW seconds (how far along), and a line after.
    Estimates live beside Taichi's cache, in tearcloth-compile-times.json."""

    def __init__(self, what, key, log=None):
        self.what, self.key, self.log = what, key, log

    def __enter__(self):
        self.t0, self.c0, self.k0 = time.perf_counter(), _compile["seconds"], _compile["kernels"]
        self.last = _estimates().get(self.key)
        say(f"compiling {self.what}: {self.hint(self.key, self.last)}", self.log)
        _compile["active"].append(self)
        return self

    @staticmethod
    def last(key):
        """{"seconds", "kernels", ...} of the set filed under key last time, or None (the app's
        first frame adds "cold": ui/background.py)."""
        return _estimates().get(key)

    @staticmethod
    def remember(key, seconds, kernels=0, **more):
        _estimates(key, {"seconds": round(seconds, 1), "kernels": kernels, **more})

    @staticmethod
    def hint(key, last=None):
        """How long the set filed under key took last time (`last`, if read already), in words."""
        last = last or _estimates().get(key)
        return (f"about {last['seconds']:.0f} s last time ({kernels(last['kernels'])})" if last
                else "the first time on this machine, up to a few minutes")

    def compiled(self, name, seconds):
        done = _compile["kernels"] - self.k0
        of = f"/{self.last['kernels']}" if self.last else ""
        left = self.last and self.last["seconds"] - (time.perf_counter() - self.t0)
        left = f", about {left:.0f} s to go" if left and left > 1 and done < self.last["kernels"] else ""
        say(f"  {name}: {seconds:.1f} s (kernel {done}{of}{left})", self.log)

    def __exit__(self, kind, value, tb):
        _compile["active"].remove(self)
        took = _compile["seconds"] - self.c0
        n = _compile["kernels"] - self.k0
        if kind is None:
            wall = time.perf_counter() - self.t0
            say(f"ready: {self.what}: {kernels(n)} in {took:.1f} s ({wall:.1f} s in all)",
                self.log)
            if n:
                _estimates(self.key, {"seconds": round(took, 1), "kernels": n})
        return False


def _estimates(key=None, value=None):
    """The file of last compile times; with key and value, records one (best effort: a
    read-only cache folder only loses the estimate)."""
    path = os.path.join(cache_folder(), "tearcloth-compile-times.json")
    try:
        with open(path) as f:
            known = json.load(f)
    except (OSError, ValueError):
        known = {}
    if key is not None:
        known[key] = value
        try:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            tmp = f"{path}.{os.getpid()}"
            with open(tmp, "w") as f:
                json.dump(known, f, indent=0, sort_keys=True)
            os.replace(tmp, path)
        except OSError:
            pass
    return known


# ------------------------------------------------------------------ ending cleanly
EXIT_TERMINATED = 143           # 128 + SIGTERM, as a shell reports a terminated program
_terminated = []


def end_cleanly_on_sigterm():
    """SIGTERM ends the program as Ctrl-C does, with a KeyboardInterrupt: the video so far
    closed and playable (ui.record.interrupt_after holds both back while a frame is written),
    the input recording saved, and Taichi's disk cache written (Taichi writes it only when the
    program ends normally, so a killed start-up compiled everything again next time);
    exit_code() then says 143. Taichi holds the GIL while it compiles: the signal takes effect
    when the kernel being compiled is done."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return

    def on_term(*_):
        _terminated.append(True)
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, on_term)


def terminated():
    """Has SIGTERM reached this process (end_cleanly_on_sigterm)?"""
    return bool(_terminated)


def exit_code(code):
    """The exit code for an interrupted run: 143 if SIGTERM ended it, else the code given."""
    return EXIT_TERMINATED if _terminated and code == 130 else code


def _has_cuda_driver():
    import ctypes
    try:
        ctypes.CDLL("libcuda.so.1")
        return True
    except OSError:
        return False


class Launcher:
    """A class kernel called through its compiled form: Taichi 1.7's own call re-reads the
    template key, the compile cache and every argument's type in Python on each launch (about
    90 us warm here; 400 us on a cold cache, as after a window's render), which is most of a
    frame's overhead on a small cloth whose whole frame is one serial kernel (`hanging`: 0.47
    ms of kernel). The first call for each set of template values goes through Taichi (it
    compiles and checks the arguments); later ones reuse that call's launch context, set the
    arguments that changed and launch (about 10 us warm, 90 us cold). Plain int, float and
    vector arguments only, on the CPU backend (where it is tested; no GPU was lent to try a
    device's asynchronous launches); for anything else, another Taichi, or after the program
    was re-initialised, it is Taichi's own call."""

    def __init__(self, obj, name):
        self.bound = getattr(obj, name)
        self.obj, self.cache, self.plan = obj, {}, None
        self.fast = 0                               # launches that went the short way
        kernel = getattr(getattr(type(obj), name), "_primal", None)
        if (kernel is None or tuple(ti.__version__[:2]) != (1, 7)
                or ti.lang.impl.current_cfg().arch != ti.x64):
            return
        plan, slot = [], 0
        for a in kernel.arguments[1:]:              # [0]: the owning object (a template)
            p = _setter(a.annotation, slot)
            if p is None:
                return
            plan.append(p)
            slot += p is not _TEMPLATE
        ret = kernel.return_type
        if ret and (len(ret) != 1 or ret[0] not in _INTS):
            return
        self.kernel, self.plan, self.returns = kernel, plan, bool(ret)
        self.templates = [i for i, p in enumerate(plan) if p is _TEMPLATE]
        self.values = [(i, p) for i, p in enumerate(plan) if p is not _TEMPLATE]

    def __call__(self, *args):
        if self.plan is None:
            return self.bound(*args)
        prog = ti.lang.impl.get_runtime().prog
        key = tuple(args[i] for i in self.templates)
        hit = self.cache.get(key)
        if hit is None or hit.prog is not prog:
            r = self.bound(*args)                   # compiles; Taichi checks the arguments
            self.cache[key] = _Compiled(prog, self.kernel, self.obj, args, len(self.plan))
            return r
        ctx, last = hit.ctx, hit.last
        for i, p in self.values:
            v = p.value(args[i])
            if v != last[i]:
                p(ctx, v)
                last[i] = v
        prog.launch_kernel(hit.compiled, ctx)
        self.fast += 1
        return ctx.get_struct_ret_int((0,)) if self.returns else None


class _Compiled:
    """One specialisation of a kernel: its compiled data, a launch context kept across calls
    (its argument buffer keeps what was set) and the values set in it."""

    def __init__(self, prog, kernel, obj, args, count):
        t_kernel = kernel.compiled_kernels[kernel.ensure_compiled(obj, *args)]
        self.prog, self.ctx = prog, t_kernel.make_launch_context()
        with _compile_level(kernel, (obj,)):        # the config the first call compiled with
            self.compiled = prog.compile_kernel(prog.config(), prog.get_device_caps(), t_kernel)
        self.last = [None] * count


_TEMPLATE = object()
_INTS = (ti.i32, ti.i64)


class _Arg:
    """How one argument goes into a launch context (Kernel.launch_kernel's recursive_set_args,
    for these types): value(v) is what is compared with the last call's."""

    def __init__(self, slot, kind, n=0):
        self.slot, self.kind, self.idx = (slot,), kind, [(slot, k) for k in range(n)]

    def value(self, v):
        if self.kind == "int":
            return int(v)
        if self.kind == "float":
            return float(v)
        return tuple(float(x) for x in v)

    def __call__(self, ctx, v):
        if self.kind == "int":
            ctx.set_arg_int(self.slot, v)
        elif self.kind == "float":
            ctx.set_arg_float(self.slot, v)
        else:
            for i, x in zip(self.idx, v):
                ctx.set_struct_arg_float(i, x)


def _setter(anno, slot):
    """The _Arg for an annotation, _TEMPLATE, or None for a type this does not handle."""
    from taichi.lang.matrix import VectorType
    if isinstance(anno, ti.template):
        return _TEMPLATE
    if anno in _INTS:
        return _Arg(slot, "int")
    if anno in (ti.f32, ti.f64):
        return _Arg(slot, "float")
    if isinstance(anno, VectorType) and anno.dtype in (ti.f32, ti.f64):
        return _Arg(slot, "vector", anno.n)
    return None
