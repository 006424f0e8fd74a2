"""Reading a text input into located problems: the one helper every reader shares.

Every deskorg reader (scenes, catalogue, haptics CSV, COCO detections, plans,
MLN text) starts the same way -- open a path or standard input, decode UTF-8
(a leading BOM, as Excel and Windows editors write, is dropped), refuse a
directory, a missing file or an input too large to be a plausible input -- and
turns every failure into a :class:`Problem` naming the file.  Use it as::

    text, name = read_text(path, "a .csv measurements file", error=SceneFileError)
    raw = load_json(text, name, error=SceneFileError)

``error`` is any callable taking ``list[Problem]`` and returning the exception
to raise, so that each reader keeps its own error class (default: :class:`~deskorg.errors.SceneFileError`,
the error family's located-problems error).
"""

from __future__ import annotations

import json
import os
import re
import stat
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from ..errors import DeskorgError, SceneFileError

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


def __getattr__(name: str):
    if name == "InputError":  # was SceneFileError under another name: beside deskorg.errors.InputError it misled
        import warnings

        from .._deprecated import REMOVED_IN

        warnings.warn("deskorg.core.reading.InputError is deskorg.errors.SceneFileError (the readers' default "
                      f"error); the old name goes in deskorg {REMOVED_IN}", DeprecationWarning, stacklevel=2)
        return SceneFileError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class InputWarning(UserWarning):
    """Something in an input that was accepted but is probably not what was meant (a near-miss key,
    an object mostly off the desk).  The message is located like a :class:`Problem`."""


def warn(problems: list[Problem]) -> None:
    """Issue one :class:`InputWarning` per problem (the CLI shows them as ``warning:`` lines)."""
    import warnings

    for p in problems:
        warnings.warn(InputWarning(str(p)), stacklevel=3)


ErrorFactory = Callable[[list[Problem]], Exception]

#: bytes read per call: an input over its bound is refused after at most this much more than the bound
_CHUNK = 1 << 20


def _kind(mode: int) -> str:
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _read_bounded(fh, name: str, expected: str, error: ErrorFactory, max_bytes: int, text: bool) -> bytes:
    """Read ``fh`` in chunks, refusing as soon as it passes ``max_bytes`` (a device's st_size says 0) or,
    for a text input, as soon as it holds a NUL byte (no text format has one: /dev/zero, a binary)."""
    parts: list[bytes] = []
    total = 0
    while True:
        chunk = fh.read(min(_CHUNK, max_bytes + 1 - total))
        if not chunk:
            break
        if text and b"\0" in chunk:
            at = total + chunk.index(b"\0")
            line = b"".join(parts).count(b"\n") + chunk[:at - total].count(b"\n") + 1
            raise error([Problem(name, line, f"holds a NUL byte at byte {at}: a binary file, expected {expected}")])
        parts.append(chunk)
        total += len(chunk)
        if total > max_bytes:
            raise error([Problem(name, None, f"larger than {max_bytes:,} bytes, expected {expected}")])
    return b"".join(parts)


class _Encoded:
    """A text stream read as UTF-8 bytes, a chunk at a time (``read(n)`` takes ``n`` characters)."""

    def __init__(self, stream):
        self.stream = stream

    def read(self, n: int) -> bytes:
        return self.stream.read(n).encode("utf-8", "surrogatepass")


def read_bytes(path: str | os.PathLike, expected: str, error: ErrorFactory = SceneFileError,
               max_bytes: int = MAX_TEXT_BYTES, text: bool = False) -> tuple[bytes, str]:
    """The bytes of ``path`` (``"-"`` is standard input) and the name to locate problems by.

    A missing file, a directory, a device, a pipe (FIFO) or a socket is refused
    before anything is read (so a FIFO nobody writes to never blocks, and
    ``/dev/zero`` is never read); reading stops as soon as the input passes
    ``max_bytes``.  ``text``: a NUL byte is refused too.  Raises ``error([Problem])``.
    """
    if str(path) == "-":
        # a text-only stdin (tests replace it with StringIO) gets the same bound and checks
        buf = getattr(sys.stdin, "buffer", None) or _Encoded(sys.stdin)
        try:
            return _read_bounded(buf, "<stdin>", expected, error, max_bytes, text), "<stdin>"
        except (OSError, ValueError) as e:
            if isinstance(e, DeskorgError):
                raise
            raise error([Problem("<stdin>", None, f"cannot read {expected} ({e})")]) from None
    name = str(path)
    if not name:
        raise error([Problem("<empty path>", None, f"no file name given, expected {expected}")])
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise error([Problem(name, None, f"is a directory, expected {expected}")])
        if not stat.S_ISREG(st.st_mode):
            raise error([Problem(name, None, f"is {_kind(st.st_mode)}, not a regular file; expected {expected}")])
        # O_NONBLOCK: should the path become a FIFO between the stat and the open, open() must not block
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(fd, "rb") as fh:
            mode = os.fstat(fh.fileno()).st_mode
            if not stat.S_ISREG(mode):
                raise error([Problem(name, None, f"is {_kind(mode)}, not a regular file; expected {expected}")])
            return _read_bounded(fh, name, expected, error, max_bytes, text), name
    except FileNotFoundError:
        raise error([Problem(name, None, f"file not found, expected {expected}")]) from None
    except PermissionError:
        raise error([Problem(name, None, f"permission denied, cannot read {expected}")]) from None
    except OSError as e:
        raise error([Problem(name, None, f"cannot read {expected} ({e.strerror or e})")]) from None


def decode_text(data: bytes, name: str, expected: str, error: ErrorFactory = SceneFileError) -> str:
    """``data`` decoded as UTF-8 (a leading BOM dropped); a decode error names the file, the line, the byte
    and the encoding expected."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        hint = ""
        try:
            data.decode("cp1252")
            hint = " (it looks like Latin-1/Windows-1252 text: re-save it as UTF-8)"
        except UnicodeDecodeError:
            pass
        raise error([Problem(name, line, f"not UTF-8 text: byte 0x{data[e.start]:02x} at column {col} "
                                         f"({e.reason}); expected {expected} encoded as UTF-8{hint}")]) from None


def read_text(path: str | os.PathLike, expected: str, error: ErrorFactory = SceneFileError,
              max_bytes: int = MAX_TEXT_BYTES) -> tuple[str, str]:
    """The text of ``path`` (``"-"`` is standard input) and the name to locate problems by.

    ``expected`` says what the input should be ("a .jsonl scene file") and ends
    each message.  Raises ``error([Problem])`` for a missing file, a directory,
    a device, pipe or socket (refused before any read), an unreadable file, an
    input over ``max_bytes`` (stopped while reading), a NUL byte or text that is
    not UTF-8.  A leading UTF-8 byte-order mark is dropped.  Split the text
    into lines with :func:`split_lines`, never ``str.splitlines``.
    """
    data, name = read_bytes(path, expected, error, max_bytes, text=True)
    return decode_text(data, name, expected, error), name


def split_lines(text: str) -> list[str]:
    """``text`` split at ``\\n`` (a ``\\r\\n`` ending dropped too) and nowhere else.

    ``str.splitlines`` also splits at U+2028, U+2029, U+0085, form feeds and
    other characters valid inside a JSON string or a CSV cell, so a name
    holding one would cut its line in two.
    """
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [ln.removesuffix("\r") for ln in lines]


_LINE_BREAKS = {"\x85": "\\u0085", "\u2028": "\\u2028", "\u2029": "\\u2029"}


def escape_line_breaks(json_text: str) -> str:
    """``json_text`` (from ``json.dumps(..., ensure_ascii=False)``) with U+0085, U+2028 and U+2029 written as
    ``\\u`` escapes: valid raw inside a JSON string, but ``str.splitlines``, editors and JavaScript break
    lines at them.  (``json.dumps`` already escapes the control characters.)"""
    for ch, esc in _LINE_BREAKS.items():
        if ch in json_text:
            json_text = json_text.replace(ch, esc)
    return json_text


#: the most items one message lists by name (the rest are counted): a refusal stays one readable line
MAX_LISTED = 10


def listed(items: Iterable[Any], limit: int = MAX_LISTED, width: int = 80) -> str:
    """``a, b, c`` for at most ``limit`` items, then ``... and 9,990 more``, each item cut to ``width``
    characters: every message that names members, columns or keys lists them through this, so that no
    refusal grows with its input."""
    shown, rest = [], 0
    for item in items:
        if len(shown) < limit:
            text = str(item)
            shown.append(text if len(text) <= width else text[:width - 3] + "...")
        else:
            rest += 1
    return ", ".join(shown) + (f" ... and {rest:,} more" if rest else "")


#: the whitespace every tool shows alike; the other controls and separators Python counts as whitespace (vertical
#: tab, form feed, U+001C-U+001F, U+0085, U+2028, U+2029) break a line in some tools (str.splitlines, Unicode-aware
#: editors) and not in others (JSON, CSV, most terminals), so an id holding one reads differently in each
PLAIN_WHITESPACE = frozenset("\t\n\r")


def hidden_characters(text: str, *, whitespace: bool = True) -> list[str]:
    """The characters of ``text`` that hide, reorder or garble what it shows, each once, in order of first
    appearance: controls (NUL, escape, DEL, C1), invisible formatting (a right-to-left override, a zero-width
    space), line and paragraph separators, lone surrogates (which no UTF-8 file can hold) and U+FFFD (the
    mark of bytes that were not valid UTF-8).  Tab, newline and carriage return count only when
    ``whitespace`` is False; the rarer line breaks (U+0085, U+2028, U+2029, vertical tab, form feed, U+001C-
    U+001F) always count (:data:`PLAIN_WHITESPACE`).  The one definition for the readers and the study app."""
    import unicodedata

    out: dict[str, None] = {}
    for c in text:
        if c not in out and (c == "\ufffd" or unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp", "Cs")) \
                and not (whitespace and c in PLAIN_WHITESPACE):
            out[c] = None
    return list(out)


def control_character(text: str) -> str | None:
    """The first of :func:`hidden_characters` of ``text`` (whitespace allowed) as ``U+0000`` (``None`` if it has
    none): ids and names must not hold a NUL, an escape sequence or a right-to-left override, which no file,
    terminal or exporter shows or keeps the same way."""
    bad = hidden_characters(text)
    return f"U+{ord(bad[0]):04X}" if bad else None


def number_text_problem(text: str) -> str | None:
    """Why ``text`` is not a number written plainly (None when it may be one; whether it parses is the
    caller's): ``int()`` and ``float()`` read ``1_0`` as 10 and ``\u0661\u0660`` (Arabic-Indic digits) or
    full-width digits as 10 too, so a typo or a pasted digit would silently become another value.  The
    one check for the readers' number cells and the CLI's number options."""
    if "_" in text:
        return "it has an underscore, which Python reads as a digit separator (1_0 as 10)"
    bad = next((c for c in text if not c.isascii()), None)
    if bad is not None:
        return f"it has the non-ASCII character {bad!r} (U+{ord(bad):04X}), which Python may read as a digit"
    return None


def plain_int(text: str) -> int | None:
    """``text`` as an integer when it is one written in ASCII digits (an optional leading minus), else None: for a
    field that takes an integer id or else a name (``"\u0661".isdigit()`` and ``"\u00b2".isdigit()`` are true;
    ``int()`` reads the first as 1 and refuses the second with a ValueError)."""
    return int(text) if text.isascii() and text.lstrip("-").isdigit() and text.count("-") <= 1 else None


#: JSON integers longer than this are refused: 10**300 still fits a float (a double reaches ~1.8e308),
#: and Python refuses to convert integers over 4,300 digits at all
MAX_INT_DIGITS = 300


class _Huge:
    """Stands in for a JSON integer too long to be a number (found after parsing, with its place)."""

    __slots__ = ("digits",)

    def __init__(self, digits: int):
        self.digits = digits


def _parse_int(s: str):
    n = len(s) - s.startswith("-")
    return _Huge(n) if n > MAX_INT_DIGITS else int(s)


_SURROGATE_PROBLEM = "holds a lone surrogate (an unpaired \\ud800-\\udfff escape), expected valid Unicode text"


def _find_bad(v, path: str = ""):
    """The place and the problem of the first too-long integer or lone surrogate in ``v`` (or ``None``)."""
    if isinstance(v, _Huge):
        return path or "the value", (f"is a {v.digits:,}-digit integer, expected a number of at most "
                                     f"{MAX_INT_DIGITS} digits (one that fits a float)")
    if isinstance(v, str):
        return (path or "the value", _SURROGATE_PROBLEM) if _has_surrogate(v) else None
    if isinstance(v, dict):
        for k, x in v.items():
            if _has_surrogate(k):
                return (f"{path}." if path else "") + "a key", _SURROGATE_PROBLEM
            found = _find_bad(x, f"{path}.{k}" if path else str(k))
            if found:
                return found
    elif isinstance(v, list):
        for i, x in enumerate(v):
            found = _find_bad(x, f"{path}[{i}]")
            if found:
                return found
    return None


def _has_surrogate(s: str) -> bool:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F]")


def load_json(text: str, name: str, error: ErrorFactory = SceneFileError, line: int | None = None) -> Any:
    """``json.loads(text)``, with a syntax error, a too-deep nesting, an integer too long to be a number
    (over :data:`MAX_INT_DIGITS` digits) or a lone surrogate raised as a located ``error``.

    ``line`` is the line ``text`` came from (JSON Lines); else the decoder's own line is used.  A
    problem inside a value names its place (``objects[2].x``) and the scene (a top-level ``scene`` id).
    A key given twice in one object is refused with the key and its line: JSON parsers disagree on
    which value wins (Python's keeps the last), so the file does not say one thing.
    """
    huge: list[int] = []
    twice: list[str] = []

    def pairs_hook(pairs):
        d = dict(pairs)
        if len(d) != len(pairs) and not twice:
            seen = set()
            twice.append(next(k for k, _ in pairs if k in seen or seen.add(k)))
        return d

    def parse_int(s: str):
        v = _parse_int(s)
        if isinstance(v, _Huge):
            huge.append(v.digits)
        return v

    try:
        value = json.loads(text, parse_int=parse_int, object_pairs_hook=pairs_hook)
    except json.JSONDecodeError as e:
        raise error([Problem(name, line if line is not None else e.lineno,
                             f"not valid JSON ({e.msg.removesuffix(' at')} at column {e.colno})")]) from None
    except RecursionError:
        raise error([Problem(name, line, "JSON nested too deeply to be a valid input")]) from None
    if twice:
        key = twice[0]
        if line is None:  # the line of the key's second appearance (as a key: followed by a colon)
            at = [m.start() for m in re.finditer(re.escape(json.dumps(key, ensure_ascii=False)) + r"\s*:", text)]
            line = text.count("\n", 0, at[1]) + 1 if len(at) > 1 else None
        shown = key if len(key) <= 80 else key[:77] + "..."
        raise error([Problem(name, line, f"key {shown!r} is given twice in one JSON object, expected each key "
                                         "once (which value is meant?)")])
    if huge or _SURROGATE_ESCAPE.search(text):
        try:
            found = _find_bad(value)
        except RecursionError:  # pragma: no cover - json.loads nests less deeply than this walk allows
            found = ("the value", "nested too deeply to be a valid input")
        if found:
            where, what = found
            scene = value.get("scene") if isinstance(value, dict) else None
            scene = scene if isinstance(scene, str) and not _has_surrogate(scene) else None
            raise error([Problem(name, line, f"{where} {what}", scene)])
    return value
