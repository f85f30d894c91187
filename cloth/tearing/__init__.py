"""Tear models behind one interface (base.TearModel): vertex splitting (Souza et al. 2014) is
the first. MODELS maps the `tear_model` name to its class."""
from .base import Change, TearModel  # noqa: F401
from .split import VertexSplit

MODELS = {VertexSplit.name: VertexSplit}


def make(name, model, state, params, hand, g):
    return MODELS[name](model, state, params, hand, g)
