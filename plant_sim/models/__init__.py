"""Component models, found by name: ``plant_sim.models.<name>`` is a model module of the
family it names in ``FAMILY`` (models.base)."""

from __future__ import annotations

import importlib

from plant_sim.models.base import FAMILIES, Model, Params


class ModelError(ValueError):
    """A model name does not exist or is not of the family it is used for."""


def module_of(family: str, name: str):
    """The module of model ``name``, checked to be a ``family`` model."""
    try:
        module = importlib.import_module(f"plant_sim.models.{name}")
    except ModuleNotFoundError:
        raise ModelError(f"{family}.model: unknown model {name!r}") from None
    if getattr(module, "FAMILY", None) != family:
        raise ModelError(f"{family}.model: {name!r} is not a {family} model")
    missing = [f for f in FAMILIES[family] if not hasattr(module, f)]
    if missing:
        raise ModelError(f"{family}.model: {name!r} lacks {', '.join(missing)}")
    return module


def require(family: str, module, chosen: str, who: str) -> None:
    """Refuse a parameter file that picks another ``family`` model than ``module``, the one
    ``who`` is compiled with (an unknown or wrong-family name gets module_of's message)."""
    built = module.__name__.rsplit(".", 1)[1]
    if chosen != built:
        module_of(family, chosen)
        raise ModelError(f"{family}.model: {who} is built with {built}, not {chosen!r}")


def create(family: str, name: str, params: Params, **context) -> Model:
    """Model ``name`` of ``family`` with its parameter section (and state, if it has one)."""
    module = module_of(family, name)
    P = module.parameters(params, **context)
    S = module.state(params, **context) if hasattr(module, "state") else None
    return Model(module, P, S)
