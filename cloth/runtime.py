"""Taichi start-up: pick the backend once per process."""
import contextlib
import io
import sys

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
            name = ti.lang.impl.current_cfg().arch.name
            print(f"taichi: arch={name}", file=log)
            return name
        except Exception:   # noqa: BLE001 - taichi raises several kinds when a device is missing
            continue
    raise BackendUnavailable(f"--arch {arch}: that backend is not available on this machine")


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
