"""Tear models behind one interface (base.TearModel), one registry: MODELS maps the `tear_model`
name to its entry; the scene's validation (`--set tear_model=`), the window and the registry
test read it. A class is imported when a cloth first asks for it (the command line checks a
name without loading Taichi's kernels)."""
import functools
import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class TearModelInfo:
    name: str               # the --set tear_model value
    module: str             # cloth.tearing.<module>
    cls: str                # the class there
    yarns: bool             # it frays into yarns, which the window draws as tubes (ui/render.py)
    cuts_tethers: bool      # a tear cuts the tethers across it (cloth/tethers.py): tethers=1 needs it
    summary: str


MODELS = {t.name: t for t in (
    TearModelInfo("split", "split", "VertexSplit", False, True, "vertex splitting (Souza et al. 2014)"),
    TearModelInfo("break", "breaking", "SpringBreak", False, False,
                  "springs vanish (the JavaScript demo's)"),
    TearModelInfo("fray", "fray", "YarnFray", True, False, "into yarns (Metaaphanon et al. 2009)"),
)}
NAMES = tuple(MODELS)


def info(name):
    return MODELS[name]


@functools.cache
def model_class(name):
    t = MODELS[name]
    return getattr(importlib.import_module(f"{__name__}.{t.module}"), t.cls)


def make(name, model, state, params, hand, g):
    return model_class(name)(model, state, params, hand, g)
