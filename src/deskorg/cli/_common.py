"""Shared CLI plumbing: error reporting, progress bars and the ``--seed`` option."""

from __future__ import annotations

import functools
import sys
import time
import warnings
from typing import Iterable, Iterator, TypeVar

import click
from rich.console import Console

from .._deprecated import REMOVED_IN
from ..core.reading import InputWarning
from ..errors import DeskorgError, InputError, SceneFileError
from . import QUIET, set_quiet
from ._numbers import plain_int, plain_number_options, plain_numbers  # noqa: F401 - the commands' one spelling

T = TypeVar("T")
err_console = Console(stderr=True)

# non-negative: numpy and the models refuse negative seeds, with a message that names no option
seed_option = click.option("--seed", type=click.IntRange(0), default=0, show_default=True,
                           help="Random seed; the same seed reproduces the same output.")


def user_error(message: str) -> click.ClickException:
    """A user error (bad input, missing extra) to raise: its message on stderr and exit status 2, like every
    command (click's own exceptions exit 1)."""
    e = click.ClickException(message)
    e.exit_code = 2
    return e


def deprecated(old: str, new: str) -> None:
    """The one warning every old spelling gives, on stderr: ``warning: OLD is deprecated and goes in deskorg
    0.3.0; use NEW`` (what the API's DeprecationWarnings say, where a user sees it)."""
    click.echo(f"warning: {old} is deprecated and goes in deskorg {REMOVED_IN}; use {new}", err=True)


def output_dir(option: str, value: str | None, old_default: str) -> str:
    """A folder command's ``-o DIR``: required from deskorg 0.3.0; left out, this release still writes to
    ``old_default``, with the deprecation warning (one rule: ``-o`` is optional only where the output is one
    stream, which then goes to stdout)."""
    if value is not None:
        return value
    deprecated(f"leaving out {option} (writing to {old_default}/)", f"{option} {old_default}")
    return old_default


def renamed_option(new: str, old: str, dest: str, required: bool = False, **kw):
    """The option ``new`` (stored as ``dest``), with its old spelling ``old`` still accepted for this release:
    hidden from --help, and a ``warning:`` line naming the new spelling when used.

    One vocabulary for every command: a model *name* is ``--model``, a model *file* is ``--model-file``, a
    scenes *file* is ``--scene-file`` (docs/format.md, "The command line": the whole vocabulary).
    """
    old_dest = "old_" + dest

    def decorator(fn):
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            was = kwargs.pop(old_dest, None)
            if was is not None:
                if kwargs.get(dest) is not None:
                    raise click.UsageError(f"{old} is the old spelling of {new}; give {new} once")
                deprecated(f"{old} {was}", f"{new} {was}")
                kwargs[dest] = was
            if required and kwargs.get(dest) is None:
                raise click.UsageError(f"Missing option '{new}'.")
            return fn(*args, **kwargs)

        wrapper = click.option(new, dest, **kw)(wrapper)
        return click.option(old, old_dest, hidden=True, type=kw.get("type"))(wrapper)

    return decorator


def model_params(specs, models) -> dict:
    """``--param`` values as ``{model: {name: value}}``: ``MODEL.NAME=VALUE`` everywhere, and plain
    ``NAME=VALUE`` where only one model is meant (``models`` has one name).  Values are JSON when they parse
    (``10``, ``0.5``, ``true``, ``null``), else strings."""
    import json

    models = list(models)
    out: dict = {}
    for spec in specs:
        key, sep, raw = spec.partition("=")
        head, dot, tail = key.strip().partition(".")
        model, name = (head, tail) if dot else ("", head)
        if not sep or not name:
            raise click.UsageError(f"--param {spec!r}: expected MODEL.NAME=VALUE, e.g. forest.n_estimators=10"
                                   + (" (or NAME=VALUE for the one model)" if len(models) == 1 else ""))
        if not dot:
            if len(models) != 1:
                raise click.UsageError(f"--param {spec!r}: several models ({', '.join(models)}); say which one, "
                                       f"e.g. {models[0]}.{name}={raw}")
            model = models[0]
        elif model not in models:
            raise click.UsageError(f"--param {spec!r}: model {model!r} is not one of the models run "
                                   f"({', '.join(models)})")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        out.setdefault(model, {})[name] = value
    return out


def refuse_empty(ctx, param, value):
    """A click callback for output options: an empty name (``--report ""``) is refused, never taken as "none"."""
    if value is not None and not str(value).strip():
        raise click.BadParameter(f"{value!r} is an empty name; expected a file or folder name, or leave the option "
                                 "out")
    return value


def _same_path(a: str, b: str) -> bool:
    import os

    try:
        return os.path.samefile(a, b)  # hard links, symlinks and ./x against x all count
    except OSError:  # one of them does not exist (yet): compare the names as the system would resolve them
        return os.path.realpath(a) == os.path.realpath(b)


def refuse_input_as_output(outputs, *inputs) -> None:
    """Refuse, before anything is read or written, an output that names one of the inputs (``-o`` naming the
    file being read would replace it, and a failed run would lose it).

    ``outputs``: ``(option, path)`` pairs (``("-o", "out.jsonl")``); ``inputs``: the paths read.  ``None``
    and ``"-"`` (standard input or output) are never compared.  An output folder that holds an input is
    refused too: the folder is replaced whole.  Every command calls it, ``tidy`` and ``place`` included.
    """
    import os

    ins = [str(i) for i in inputs if i is not None and str(i) != "-"]
    outputs = [(option, str(out)) for option, out in outputs if out is not None and str(out) not in ("-", "")]
    for j, (option, out) in enumerate(outputs):
        for other, out2 in outputs[:j]:
            if _same_path(out, out2):
                raise InputError(f"{option} {out}: also given as {other}; expected a different name for each output "
                                 "(nothing was written)")
        for i in ins:
            inside = os.path.isdir(out) and os.path.realpath(i).startswith(os.path.realpath(out) + os.sep)
            if _same_path(out, i) or inside:
                where = "holds the input" if inside else "is the input"
                raise InputError(f"{option} {out}: {where} {i}; writing there would replace what is being read, "
                                 "expected another name (nothing was written)")


def desk_size_option(text: str):
    """``--desk-size WxD`` (metres, ``1.6x0.9``) as a :class:`~deskorg.core.domain.Desk`; anything else (an
    underscore, a zero, an infinity) is refused naming the option."""
    import math

    from ..core.domain import Desk

    error = f"--desk-size {text!r} is not WIDTHxDEPTH in metres, e.g. 1.6x0.9"
    w, d = plain_numbers(text.lower().replace("×", "x"), error, sep="x", count=2)
    if not (0 < w < math.inf and 0 < d < math.inf):
        raise InputError(error)
    return Desk(w, d)


def _check_jobs(ctx, param, value):
    if value is not None and value != -1 and value < 1:
        raise click.BadParameter(f"{value} is not -1 (all cores) or a positive number of processes")
    return value


# one spelling and one check for every command that runs in parallel
jobs_option = click.option("--jobs", default=-1, show_default=True, type=int, callback=_check_jobs,
                           help="Parallel processes (-1: all cores).")


def friendly_errors(fn):
    """Turn deskorg's errors (:class:`deskorg.errors.DeskorgError`) and file-system errors on a named path into
    messages on stderr and exit status 2 (nothing written).

    Nothing else is caught: a ``KeyError``, ``TypeError`` or plain ``ValueError`` that escapes deskorg is a
    bug, and its traceback is what the user (and the bug report) needs.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                # an input warning (a near-miss key, an object off the desk) is one located line, every time
                warnings.simplefilter("always", InputWarning)
                shown = warnings.showwarning

                def show(message, category, *rest, **kw):
                    if issubclass(category, InputWarning):
                        click.echo(f"warning: {message}", err=True)
                    else:
                        shown(message, category, *rest, **kw)

                warnings.showwarning = show
                return fn(*args, **kwargs)
        except SceneFileError as e:
            for p in e.problems:
                click.echo(f"error: {p}", err=True)
            n = len(e.problems)
            click.echo(f"{n} problem{'s' if n != 1 else ''} found; nothing was written.", err=True)
            sys.exit(2)
        except DeskorgError as e:  # every error deskorg raises on purpose, whatever its builtin base
            problems = getattr(e, "problems", None) or [e]
            for p in problems:
                click.echo(f"error: {p}", err=True)
            sys.exit(2)
        except OSError as e:
            if e.filename is None:  # not about a path the user named: let it show where it came from
                raise
            # e.g. an output in a directory that cannot be created or written
            click.echo(f"error: {e.filename}: {e.strerror or e}", err=True)
            sys.exit(2)

    return wrapper


# -q on the group or on a long-running command: progress and status lines off, errors and warnings kept
quiet_option = click.option("-q", "--quiet", is_flag=True, expose_value=False, is_eager=True, callback=set_quiet,
                            help="No progress bars or status lines on stderr (errors and warnings still show).")

#: a plain progress line at most this often (seconds) when stderr is not a terminal, and the first one by then
LINE_EVERY_S = 10.0


def progress(items: Iterable[T], description: str, total: int | None = None) -> Iterator[T]:
    """Iterate with a progress bar on stderr, with the time elapsed and an estimate of the time left.

    When stderr is not a terminal (a log file, CI) a plain line (``done/total``, percent, elapsed, about how
    long is left) is written for the first item done after a second, then at every tenth of the way or
    every :data:`LINE_EVERY_S` seconds, whichever comes first, so long runs show that they move (work done
    within a second stays quiet).  Nothing with ``-q``.
    """
    items = list(items) if total is None and not hasattr(items, "__len__") else items
    total = len(items) if total is None else total
    if QUIET["on"]:
        yield from items
        return
    if not err_console.is_terminal:
        yield from _progress_lines(items, description, total)
        return
    from rich.progress import (  # a terminal only
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("left"), TimeRemainingColumn())
    with Progress(*columns, console=err_console, transient=True) as bar:
        task = bar.add_task(description, total=total)
        for item in items:
            yield item
            bar.advance(task)


def _progress_lines(items: Iterable[T], description: str, total: int) -> Iterator[T]:
    from ..experiments.progress import ProgressUpdate

    start = time.monotonic()
    last = None
    step = max(1, total // 10) if total else 0
    done = 0
    for item in items:
        yield item
        done += 1
        now = time.monotonic()
        if now - start < 1.0:  # quick work stays quiet
            continue
        if last is None or done == total or (step and done % step == 0) or now - last >= LINE_EVERY_S:
            last = now
            click.echo("    " + ProgressUpdate(description, done, total, now - start).line(), err=True)


def plural(n: int, word: str, many: str | None = None) -> str:
    """``1 scene``, ``2 scenes``, ``1 study``, ``3 studies``: a count with its noun."""
    if n == 1:
        return f"{n} {word}"
    if many is None:
        many = word[:-1] + "ies" if word.endswith("y") and word[-2:-1] not in "aeiou" else word + "s"
    return f"{n} {many}"


def info(message: str) -> None:
    """A status line on stderr, so stdout stays clean for pipes (none with ``-q``); into a pipe or a log it is
    one line, however long (rich would wrap it at 80 columns)."""
    if not QUIET["on"]:
        err_console.print(message, highlight=False, soft_wrap=not err_console.is_terminal)
