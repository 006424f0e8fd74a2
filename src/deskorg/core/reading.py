"""Reading a text input into located problems: the one helper every reader shares.

Every deskorg reader (scenes, catalogue, haptics CSV, COCO detections, plans,
MLN text) starts the same way -- open a path or standard input, decode UTF-8
(a leading BOM, as Excel and Windows editors write, is dropped), refuse a
directory, a missing file or an input too large to be a plausible input -- and
turns every failure into a :class:`Problem` naming the file.  Use it as::

    text, name = read_text(path, "a .csv measurements file", error=SceneFileError)
    raw = load_json(text, name, error=SceneFileError)

``error`` is any callable taking ``list[Problem]`` and returning the exception
to raise, so that each reader keeps its own error class.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import SceneFileError

#: the largest text input read whole (a 20,000-scene file of 200 objects is ~1 GiB; larger is a mistake)
MAX_TEXT_BYTES = 2 * 1024**3


def _label(v) -> str:
    """An id as typed when plain, else quoted: a newline in an id must not split a problem's line."""
    v = str(v)
    return v if v and v.isprintable() and not any(c.isspace() for c in v) else repr(v)


@dataclass(frozen=True)
class Problem:
    """One validation problem, located as precisely as the input allows."""

    file: str
    line: int | None
    message: str
    scene: str | None = None
    object: str | None = None

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        if self.scene is not None:
            where += f" scene {_label(self.scene)}"
        if self.object is not None:
            where += f" object {_label(self.object)}"
        return f"{where}: {self.message}"


#: the default error: deskorg's located-problems error (``.problems``), one of the error family
InputError = SceneFileError


class InputWarning(UserWarning):
    """Something in an input that was accepted but is probably not what was meant (a near-miss key,
    an object mostly off the desk).  The message is located like a :class:`Problem`."""


def warn(problems: list[Problem]) -> None:
    """Issue one :class:`InputWarning` per problem (the CLI shows them as ``warning:`` lines)."""
    import warnings

    for p in problems:
        warnings.warn(InputWarning(str(p)), stacklevel=3)


ErrorFactory = Callable[[list[Problem]], Exception]


def read_text(path: str | os.PathLike, expected: str, error: ErrorFactory = InputError,
              max_bytes: int = MAX_TEXT_BYTES) -> tuple[str, str]:
    """The text of ``path`` (``"-"`` is standard input) and the name to locate problems by.

    ``expected`` says what the input should be ("a .jsonl scene file") and ends
    each message.  Raises ``error([Problem])`` for a missing file, a directory,
    an unreadable file, an input over ``max_bytes`` or text that is not UTF-8.
    A leading UTF-8 byte-order mark is dropped.
    """
    if str(path) == "-":
        name = "<stdin>"
        try:
            data = sys.stdin.buffer.read(max_bytes + 1) if hasattr(sys.stdin, "buffer") else None
        except (OSError, ValueError):
            data = None
        if data is None:  # a text-only stdin (tests replace it with StringIO)
            text = sys.stdin.read()
            return text.removeprefix("\ufeff"), name
    else:
        name = str(path)
        if not name:
            raise error([Problem("<empty path>", None, f"no file name given, expected {expected}")])
        p = Path(path)
        try:
            if p.is_dir():
                raise error([Problem(name, None, f"is a directory, expected {expected}")])
            with open(p, "rb") as fh:
                data = fh.read(max_bytes + 1)
        except FileNotFoundError:
            raise error([Problem(name, None, f"file not found, expected {expected}")]) from None
        except PermissionError:
            raise error([Problem(name, None, f"permission denied, cannot read {expected}")]) from None
        except OSError as e:
            raise error([Problem(name, None, f"cannot read {expected} ({e.strerror or e})")]) from None
    if len(data) > max_bytes:
        raise error([Problem(name, None, f"larger than {max_bytes:,} bytes, expected {expected}")])
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise error([Problem(name, line, f"not UTF-8 text ({e.reason} at byte {e.start}), expected {expected}")]) \
            from None
    return text, name


def load_json(text: str, name: str, error: ErrorFactory = InputError, line: int | None = None) -> Any:
    """``json.loads(text)``, with a syntax error or a too-deep nesting raised as a located ``error``.

    ``line`` is the line ``text`` came from (JSON Lines); else the decoder's own line is used.
    """
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise error([Problem(name, line if line is not None else e.lineno,
                             f"not valid JSON ({e.msg} at column {e.colno})")]) from None
    except RecursionError:
        raise error([Problem(name, line, "JSON nested too deeply to be a valid input")]) from None
