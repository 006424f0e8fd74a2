"""Safe file writing: every output goes to a temporary file that is renamed into place.

A crash or a validation error half-way never leaves a truncated output or
clobbers the previous version.
"""

from __future__ import annotations

import errno
import os
import shutil
import stat
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Iterator

from ..errors import OutputPathError

#: written into every folder :func:`atomic_dir` makes, so that a later run may replace it whole
OUTPUT_MARKER = ".deskorg-output"


def _refuse(path: str, why: str) -> OutputPathError:
    return OutputPathError(errno.EINVAL, why, path)


def _unwritable_parent(path: Path) -> str | None:
    """Why no file or folder can be made at ``path`` (its nearest existing ancestor is not a writable folder)."""
    parent = path.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"cannot be made: {parent} is not a folder"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot be made: permission denied to write into {parent}"
    return None


def _non_regular(path: Path) -> str | None:
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return _unwritable_parent(path)
    except OSError as e:  # e.g. a path through a file ("file/out.jsonl": not a directory)
        return f"cannot be an output ({e.strerror})"
    if stat.S_ISLNK(st.st_mode):
        return "is a symbolic link; refusing to replace it, expected a regular file or a new name"
    if stat.S_ISDIR(st.st_mode):
        return "is a directory, expected a file name"
    if not stat.S_ISREG(st.st_mode):
        return "is a device, pipe or socket, not a regular file; refusing to replace it"
    return None


def check_output_file(path: str | os.PathLike) -> Path:
    """``path`` as a :class:`Path`, or ``OSError`` when it cannot be an output file: an empty name,
    or an existing symbolic link, directory, device, pipe or socket (which a rename would replace)."""
    if not str(path):
        raise _refuse("<empty path>", "no output file name given (-o \"\")")
    p = Path(path)
    why = _non_regular(p)
    if why:
        raise _refuse(str(path), why)
    return p


def check_output_dir(path: str | os.PathLike) -> Path:
    """``path`` as a :class:`Path` when :func:`atomic_dir` may write it (new, empty, or an earlier
    output); else ``OSError`` -- check before long work, so that it is not lost at the end."""
    if not str(path):
        raise _refuse("<empty path>", "no output folder name given (-o \"\")")
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        why = _unwritable_parent(path)
        if why:
            raise _refuse(str(path), why) from None
        return path
    except OSError as e:
        raise _refuse(str(path), f"cannot be an output folder ({e.strerror})") from None
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode):
        raise _refuse(str(path), "exists and is not a folder; expected a new or earlier output folder")
    entries = os.listdir(path)
    if entries and OUTPUT_MARKER not in entries:
        n = len(entries)
        raise _refuse(str(path), f"holds {n} {'file' if n == 1 else 'files'} deskorg did not write; refusing to "
                                 f"replace {'it' if n == 1 else 'them'}, expected a new, empty or earlier output folder")
    return path


@contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Write a multi-file output into a temporary folder that replaces ``path`` whole on success.

    Yields the temporary folder to write into.  On an exception it is removed
    and ``path`` is untouched; on success ``path`` holds exactly what was
    written (a rerun never mixes two runs' files).  An existing ``path`` is
    replaced only when it is empty or an earlier output of this function
    (it holds :data:`OUTPUT_MARKER`); a folder of other files, a symbolic link
    or a non-folder raises ``OSError`` before anything is written.
    """
    path = check_output_dir(path)
    old = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    except OSError as e:
        raise type(e)(e.errno, e.strerror, str(path)) from None
    try:
        yield tmp
        (tmp / OUTPUT_MARKER).write_text("written by deskorg; the next run into this folder replaces it whole\n",
                                         encoding="utf-8")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700 folders
        if old:
            backup = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
            os.rmdir(backup)
            os.replace(path, backup)
            os.replace(tmp, path)
            shutil.rmtree(backup, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        # name the file inside the folder the user asked for, not inside our temporary folder
        where = str(e.filename) if e.filename is not None else None
        if where is None or where.startswith(str(tmp)):
            inside = where[len(str(tmp)):].lstrip(os.sep) if where else ""
            raise type(e)(e.errno, e.strerror or str(e), str(path / inside) if inside else str(path)) from None
        raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = "utf-8",
                private: bool = False) -> Iterator[IO]:
    """Open ``path`` for writing through a temporary file renamed on success.

    ``"-"`` writes to standard output instead.  On an exception the temporary
    file is removed and the destination is untouched.  ``private`` keeps the
    file readable by its owner only (0600) from creation on.
    """
    if str(path) == "-":
        if "b" in mode:
            yield sys.stdout.buffer
        else:
            yield sys.stdout
        return
    path = check_output_file(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as e:  # name the output the user asked for, not its parent or our temporary file
        raise type(e)(e.errno, e.strerror, str(path)) from None
    try:
        with os.fdopen(fd, mode, encoding=None if "b" in mode else encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates 0600 files; give the output the permissions a plain open() would.
        if not private:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise _named(e, path) from None
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _named(e: OSError, path) -> OSError:
    """``e`` naming the output the user asked for (a full disk's ENOSPC from write() names no file)."""
    if e.filename is None or str(e.filename).endswith(".tmp"):
        return type(e)(e.errno, e.strerror or str(e), str(path))
    return e


def atomic_write_text(path: str | os.PathLike, text: str, private: bool = False) -> None:
    """Write ``text`` to ``path`` atomically (``private``: owner-only, see :func:`atomic_open`)."""
    with atomic_open(path, "w", private=private) as fh:
        fh.write(text)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def atomic_write_many(outputs: list[tuple[str | os.PathLike, str | bytes]]) -> None:
    """Write several files as one step: every temporary file is written before any is renamed.

    A failure while writing (a full disk, an unwritable folder, a refused
    target) leaves every destination untouched.  ``"-"`` entries go to
    standard output after the files are in place.
    """
    staged: list[tuple[str, Path]] = []
    to_stdout: list[str | bytes] = []
    try:
        for path, data in outputs:
            if str(path) == "-":
                to_stdout.append(data)
                continue
            dest = check_output_file(path)
            try:
                dest.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
            except OSError as e:
                raise type(e)(e.errno, e.strerror, str(path)) from None
            staged.append((tmp, dest))
            try:
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data.encode("utf-8") if isinstance(data, str) else data)
                    fh.flush()
                    os.fsync(fh.fileno())
            except OSError as e:
                raise _named(e, path) from None
        umask = os.umask(0)
        os.umask(umask)
        for tmp, dest in staged:
            os.chmod(tmp, 0o666 & ~umask)
            os.replace(tmp, dest)
    except BaseException:
        for tmp, _ in staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        raise
    for data in to_stdout:
        if isinstance(data, bytes):
            sys.stdout.buffer.write(data)
        else:
            sys.stdout.write(data)
    sys.stdout.flush()
