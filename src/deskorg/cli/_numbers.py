"""Numbers on the command line, read as written: ``int()`` and ``float()`` (and so click's number types) read
``1_0`` as 10, so a typo for 1.0 would silently become ten times it.  Apart from ``cli._common`` (which
re-exports both) because the command group applies :func:`plain_number_options` itself and ``_common``
imports the group."""

from __future__ import annotations

import click

from ..errors import InputError


def plain_numbers(text: str, error: str, *, kind: type = float, sep: str = ",", count: int | None = None) -> tuple:
    """The numbers in ``text`` between ``sep`` (blank parts skipped in a list; with ``count`` every part must be a
    number, so ``1.6xx0.9`` is refused), each read by ``kind`` (``int`` or ``float``), or
    :class:`~deskorg.errors.InputError` with the message ``error`` for a part that is not a number, for ``count``
    parts (when given) not being there, and for an underscore anywhere: ``int()`` and ``float()`` read ``1_0`` as
    10, so a typo for 1.0 would silently become ten times it."""
    try:
        out = tuple(kind(p) for p in text.split(sep) if count is not None or p.strip())
    except ValueError:
        out = None
    if out is None or "_" in text or (count is not None and len(out) != count):
        raise InputError(error)
    return out


def _refuse_underscore(ptype: click.ParamType, value, param, ctx) -> None:
    if isinstance(value, str) and "_" in value:
        ptype.fail(f"{value!r} is not a plain number: it has an underscore, which Python reads as a digit "
                   "separator (1_0 as 10); expected digits only, e.g. 10 or 0.5", param, ctx)


class _PlainInt(click.types.IntParamType):
    def convert(self, value, param, ctx):
        _refuse_underscore(self, value, param, ctx)
        return super().convert(value, param, ctx)


class _PlainFloat(click.types.FloatParamType):
    def convert(self, value, param, ctx):
        _refuse_underscore(self, value, param, ctx)
        return super().convert(value, param, ctx)


class _PlainIntRange(click.IntRange):
    def convert(self, value, param, ctx):
        _refuse_underscore(self, value, param, ctx)
        return super().convert(value, param, ctx)


class _PlainFloatRange(click.FloatRange):
    def convert(self, value, param, ctx):
        _refuse_underscore(self, value, param, ctx)
        return super().convert(value, param, ctx)


def plain_number_options(cmd: click.Command) -> click.Command:
    """``cmd`` (and, for a group, each of its commands) with every integer and float option refusing a value
    with an underscore, as :func:`plain_numbers` does (click reads ``--scenes 1_0`` as 10); ranges, help and
    metavars unchanged.  Idempotent: the CLI applies it to each command it looks up."""
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            plain_number_options(sub)
        return cmd
    for p in cmd.params:
        t = p.type
        if isinstance(t, (_PlainInt, _PlainFloat, _PlainIntRange, _PlainFloatRange)):
            continue
        if type(t) is click.IntRange:
            p.type = _PlainIntRange(t.min, t.max, t.min_open, t.max_open, t.clamp)
        elif type(t) is click.FloatRange:
            p.type = _PlainFloatRange(t.min, t.max, t.min_open, t.max_open, t.clamp)
        elif type(t) is click.types.IntParamType:
            p.type = _PlainInt()
        elif type(t) is click.types.FloatParamType:
            p.type = _PlainFloat()
    return cmd
