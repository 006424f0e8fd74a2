"""The object catalogue: the objects a scene is drawn from.

A catalogue is a JSON file ``{"objects": [...]}`` whose entries use the scene
format's object keys (``id`` is the catalogue item's slug) plus optional flags
``container`` (others can be put IN it), ``writing`` (can stand IN a
container) and ``upright`` ([w, d] footprint when standing in a container).
See ``docs/catalogue.md``.
"""

from __future__ import annotations

import os
from dataclasses import replace
from importlib import resources

from .domain import ATTRIBUTES, DeskObject
from .reading import load_json, read_text, warn
from .scenefile import Checker, Problem, SceneFileError

DEFAULT_CATALOGUE = "catalogue.json"


def _check_flags(chk: Checker, obj: DeskObject) -> None:
    for flag in ("container", "writing"):
        if flag in obj.extra and not isinstance(obj.extra[flag], bool):
            chk.add(None, f"{flag} {obj.extra[flag]!r} is not true or false", None, obj.id)
    up = obj.extra.get("upright")
    if up is not None and not (isinstance(up, list) and len(up) == 2
                               and all(isinstance(v, (int, float)) and v > 0 for v in up)):
        chk.add(None, f"upright {up!r} is not a [w, d] pair of positive numbers", None, obj.id)
    missing = [a for a in ATTRIBUTES if obj.attribute(a) is None] + [k for k in ("w", "d") if getattr(obj, k) is None]
    if missing:
        chk.add(None, f"missing {', '.join(missing)}: catalogue items need every attribute and a footprint w, d",
                None, obj.id)


def load_catalogue(path: str | os.PathLike | None = None) -> tuple[DeskObject, ...]:
    """Load and validate a catalogue; ``None`` loads the bundled default.

    Raises :class:`~deskorg.core.scenefile.SceneFileError` listing every problem.
    """
    if path is None:
        text = resources.files("deskorg.data").joinpath(DEFAULT_CATALOGUE).read_text(encoding="utf-8")
        name = f"<bundled {DEFAULT_CATALOGUE}>"
    else:
        text, name = read_text(path, "a JSON catalogue file", SceneFileError)
    raw = load_json(text, name, SceneFileError)
    chk = Checker(name)
    items = raw.get("objects") if isinstance(raw, dict) else None
    if not isinstance(items, list) or not items:
        raise SceneFileError([Problem(name, None, "expected an object with a non-empty 'objects' list")])
    out = chk.unique_objects(items, None, None, "in the catalogue")
    for o in out:
        _check_flags(chk, o)
    warn(chk.warnings)  # shown even when the file also has errors
    if chk.problems:
        raise SceneFileError(chk.problems)
    return tuple(out)


def is_container(item: DeskObject) -> bool:
    return bool(item.extra.get("container", False))


def is_writing_tool(item: DeskObject) -> bool:
    return bool(item.extra.get("writing", False))


def instance(item: DeskObject, oid: str, **changes) -> DeskObject:
    """A scene object made from a catalogue item: new id, ``item`` key naming the catalogue entry.

    Catalogue-only flags (``container``, ``writing``, ``upright``) are kept in
    ``extra`` so that later stages (layout, planning) still know them.
    """
    extra = dict(item.extra)
    extra["item"] = item.id
    return replace(item, id=oid, extra=extra, **changes)
