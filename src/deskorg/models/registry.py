"""The model registry: which models exist and how to make one by name.

:data:`MODELS` is a plain dict ``name -> "module:Class"``; adding a model is
one line (``"mln": "deskorg.models.mln:MLNOrganizer"``; a class object works
too).  A model's module is imported only when that model is made or loaded,
so ``make_model("random")`` loads neither the MLN engine nor scipy.
:func:`make_model` builds one by name, :func:`model_class` resolves a name,
:func:`model_name` names a model's class, :func:`k_range` says which scene
sizes a fitted model accepts.  The model file format (save/load) lives in
:mod:`deskorg.models.persistence`.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .._deprecated import moved
from ..errors import InputError, InvalidParameterError
from .base import MAX_STORED_K

#: model name -> "module:Class" (imported on first use) or the class itself; every one follows the
#: organizer interface (deskorg.models.base)
MODELS: dict[str, str | type] = {
    "forest": "deskorg.models.forest:ForestOrganizer",
    "forest-anyk": "deskorg.models.forest:AnyKForestOrganizer",
    "random": "deskorg.models.random:RandomOrganizer",
    "mln": "deskorg.models.mln:MLNOrganizer",
}

#: the most objects one scene may have for any model (a file or a request claiming more is refused)
MAX_K = MAX_STORED_K

#: the most objects a model organises in one scene, where less than MAX_K: forest-anyk's joint
#: decoding was measured to lay out desks of up to 40 objects (docs/model-format.md) and grows
#: steeply beyond; a 200-object desk ran for minutes without an answer.  mln's decoding grows as
#: steeply: one desk of 60 objects 8 s, 80 objects 36 s, 100 objects 179 s (load 13-15 on 2 cores)
#: before the greedy's prefilter and faster LPs, 8.2 s at 100 objects since, and 200 objects still
#: minutes (docs/model-format.md), so a 200-object desk is refused at once rather than left running
ORGANIZE_K: dict[str, int] = {"forest-anyk": 60, "mln": 100}

_PERSISTENCE = ("load_model", "save_model", "read_meta", "model_bytes", "FORMAT", "FORMAT_VERSION")
# The file format moved to persistence.py; importable from here, with a DeprecationWarning, for one release
# (by name, so registry and persistence do not import each other).  MODEL_NAMES follows MODELS even when a
# model is registered after import.
__getattr__ = moved(__name__, {n: "deskorg.models.persistence" for n in _PERSISTENCE},
                    computed={"MODEL_NAMES": lambda: tuple(MODELS)})


def model_names() -> tuple[str, ...]:
    """The registered model names, in registration order."""
    return tuple(MODELS)


def _spelled(entry: str | type) -> str:
    return entry if isinstance(entry, str) else f"{entry.__module__}:{entry.__qualname__}"


def model_class(name: str) -> type:
    """The estimator class registered as ``name`` (its module imported now, if it was not);
    :class:`~deskorg.errors.InputError` naming an unknown model."""
    try:
        entry = MODELS[name]
    except (KeyError, TypeError):
        raise InputError(f"model {name!r} is not known; expected one of {', '.join(MODELS)}") from None
    if not isinstance(entry, str):
        return entry
    module, _, cls = entry.partition(":")
    return getattr(import_module(module), cls)


def make_model(name: str, **params: Any):
    """A new, unfitted model by registry name; ``params`` are its hyper-parameters.

    Raises :class:`~deskorg.errors.InputError` naming an unknown model, and
    :class:`~deskorg.errors.InvalidParameterError` naming an unknown parameter.
    """
    cls = model_class(name)
    valid = set(cls().get_params(deep=False))
    bad = sorted(set(params) - valid)
    if bad:
        raise InvalidParameterError(f"model {name!r}: no parameter {', '.join(bad)}; "
                                    f"its parameters are {', '.join(sorted(valid))}")
    return cls(**params)


def model_name(model) -> str:
    """The registry name of ``model``'s class; :class:`~deskorg.errors.InputError` for an unregistered class.

    Compares spellings (``module:Class``), so naming a model imports no other model's module.
    """
    mine = _spelled(type(model))
    for name, entry in MODELS.items():
        if entry is type(model) or _spelled(entry) == mine:
            return name
    raise InputError(f"{type(model).__name__} is not a registered model ({', '.join(MODELS)})")


def k_range(model) -> tuple[int, int]:
    """The smallest and largest number of objects a scene may have for fitted ``model``.

    ``forest`` accepts exactly the K it was trained on; the other models any K
    from 1 up to their :data:`ORGANIZE_K` entry, else :data:`MAX_K`.
    """
    k = getattr(model, "k_", None)
    if k is not None:
        return int(k), int(k)
    return 1, ORGANIZE_K.get(model_name(model), MAX_K)


def unorganizable(scenes, model, file: str) -> list:
    """The scenes ``model`` cannot organise, found before any prediction or decoding: one
    :class:`~deskorg.core.scenefile.Problem` per scene (empty when all can be organised).

    A scene whose objects' footprints add up to more than the desk's area
    cannot be laid out whatever the model predicts; one with more or fewer
    objects than :func:`k_range` allows is outside what the model supports.
    """
    from ..core.scenefile import Problem

    lo, hi = k_range(model)
    problems = []
    for s in scenes:
        if not lo <= s.k <= hi:
            want = f"only {lo}" if lo == hi else f"{lo} to {hi}"
            hint = (" (model 'forest-anyk' takes any K)" if lo == hi else
                    "; split the desk into smaller scenes" if s.k > hi else "")
            problems.append(Problem(file, None, f"{s.k} objects, but this {model_name(model)!r} model accepts "
                                                f"{want} objects per scene{hint}", s.scene))
            continue
        sizes = [(o.w, o.d) for o in s.objects if o.w is not None and o.d is not None]
        total = sum(w * d for w, d in sizes)
        desk = s.desk.width * s.desk.depth
        if total > desk:
            problems.append(Problem(file, None, f"the {len(sizes)} footprints cover {total:.3g} m2, more than the "
                                                f"{s.desk.width:g} x {s.desk.depth:g} desk ({desk:.3g} m2): they "
                                                "cannot all fit; use a larger desk or fewer objects", s.scene))
    return problems
