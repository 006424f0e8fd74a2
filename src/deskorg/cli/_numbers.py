"""Numbers on the command line, read as written: ``int()`` and ``float()`` (and so click's number types) read
``1_0`` as 10, and Arabic-Indic or full-width digits as ASCII ones, so a typo for 1.0 would silently become ten
times it (:func:`deskorg.core.reading.number_text_problem`, the readers' check too).  Apart from ``cli._common`` (which
re-exports both) because the command group applies :func:`plain_number_options` itself and ``_common``
imports the group."""

from __future__ import annotations

import click

from ..core.reading import number_text_problem, plain_int  # noqa: F401 - plain_int: the commands' spelling
from ..errors import InputError


def plain_numbers(text: str, error: str, *, kind: type = float, sep: str = ",", count: int | None = None) -> tuple:
    """The numbers in ``text`` between ``sep`` (blank parts skipped in a list; with ``count`` every part must be a
    number, so ``1.6xx0.9`` is refused), each read by ``kind`` (``int`` or ``float``), or
    :class:`~deskorg.errors.InputError` with the message ``error`` for a part that is not a number, for ``count``
    parts (when given) not being there, and for an underscore or a non-ASCII character anywhere (the reason is
    added to ``error``): ``int()`` reads ``1_0`` and ``\u0661\u0660`` as 10."""
    why = number_text_problem(text)
    if why:
        raise InputError(f"{error} ({why})")
    try:
        out = tuple(kind(p) for p in text.split(sep) if count is not None or p.strip())
    except ValueError:
        out = None
    if out is None or (count is not None and len(out) != count):
        raise InputError(error)
    return out


def _refuse_underscore(ptype: click.ParamType, value, param, ctx) -> None:
    why = number_text_problem(value) if isinstance(value, str) else None
    if why:
        ptype.fail(f"{value!r} is not a plain number: {why}; expected digits only, e.g. 10 or 0.5", param, ctx)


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


_PLAIN = (_PlainInt, _PlainFloat, _PlainIntRange, _PlainFloatRange)


def _plain_type(t: click.ParamType) -> click.ParamType:
    if isinstance(t, _PLAIN):
        return t
    if type(t) is click.IntRange:
        return _PlainIntRange(t.min, t.max, t.min_open, t.max_open, t.clamp)
    if type(t) is click.FloatRange:
        return _PlainFloatRange(t.min, t.max, t.min_open, t.max_open, t.clamp)
    if type(t) is click.types.IntParamType:
        return _PlainInt()
    if type(t) is click.types.FloatParamType:
        return _PlainFloat()
    if type(t) is click.Tuple:  # type=(float, float): each part is read by its own type
        parts = [_plain_type(x) for x in t.types]
        if any(a is not b for a, b in zip(parts, t.types)):
            return click.Tuple(parts)
    return t


def plain_number_options(cmd: click.Command) -> click.Command:
    """``cmd`` (and, for a group, each of its commands) with every integer and float option (and each such part
    of a tuple option) refusing a value with an underscore or a non-ASCII character, as :func:`plain_numbers`
    does (click reads ``--scenes 1_0`` as 10); ranges, help and metavars unchanged.  Idempotent: the CLI
    applies it to each command it looks up."""
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            plain_number_options(sub)
        return cmd
    for p in cmd.params:
        p.type = _plain_type(p.type)
    return cmd
