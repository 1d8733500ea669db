"""Component models, found by name: ``plant_sim.models.<name>`` defines ``MODEL``."""

from __future__ import annotations

import importlib

from plant_sim.models.base import FAMILIES, Params


class ModelError(ValueError):
    """A model name does not exist or is not of the family it is used for."""


def create(family: str, name: str, params: Params, **context):
    """Instantiate model ``name`` of ``family`` with its parameter section."""
    base = FAMILIES[family]
    try:
        module = importlib.import_module(f"plant_sim.models.{name}")
    except ModuleNotFoundError:
        raise ModelError(f"{family}.model: unknown model {name!r}") from None
    cls = getattr(module, "MODEL", None)
    if cls is None or not issubclass(cls, base):
        raise ModelError(f"{family}.model: {name!r} is not a {base.__name__} model")
    return cls(params, **context)
