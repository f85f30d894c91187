"""Tear models behind one interface (base.TearModel): vertex splitting (Souza et al. 2014),
spring breaking (the JavaScript demo's) and fraying into yarns (Metaaphanon et al. 2009). MODELS
maps the `tear_model` name to its class."""
from .base import Change, TearModel  # noqa: F401
from .breaking import SpringBreak
from .fray import YarnFray
from .split import VertexSplit

MODELS = {VertexSplit.name: VertexSplit, SpringBreak.name: SpringBreak, YarnFray.name: YarnFray}


def make(name, model, state, params, hand, g):
    return MODELS[name](model, state, params, hand, g)
