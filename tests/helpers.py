"""Helpers shared by the tests (import as `from tests.helpers import box`)."""

from __future__ import annotations

from deskorg.core.domain import DeskObject


def box(oid: str, x: float, y: float, w: float = 0.1, d: float = 0.1, **attrs) -> DeskObject:
    defaults = dict(color="red", shape="cube", size="small", weight="light", rigidity="hard", utility=4)
    defaults.update(attrs)
    return DeskObject(id=oid, name=oid, x=x, y=y, w=w, d=d, **defaults)
