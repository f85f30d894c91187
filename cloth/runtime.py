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
