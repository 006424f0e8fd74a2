"""An on-disk cache of text embeddings, keyed by the text and the hash of the weights that encoded it.

Each embedding is one ``.npy`` file (numpy's plain array format, read with ``allow_pickle=False``) named by
the SHA-256 of the text, under a directory named by the encoder and its weights' hash, so other weights never
see these vectors.  Files are written to a temporary name and renamed, so a crash or a concurrent writer
never leaves a half-written entry; an unreadable entry counts as a miss and is rewritten.

The default directory is ``$DESKORG_CACHE_DIR``, else ``$XDG_CACHE_HOME/deskorg``, else ``~/.cache/deskorg``.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

__all__ = ["MEMORY_TEXTS", "BoundedMemory", "EmbeddingCache", "default_cache_dir", "user_cache_dir"]

CACHE_ENV = "DESKORG_CACHE_DIR"


def user_cache_dir() -> Path:
    """The user's cache directory, whatever ``$DESKORG_CACHE_DIR`` says: ``$XDG_CACHE_HOME/deskorg``, else
    ``~/.cache/deskorg``."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "deskorg"


def default_cache_dir() -> Path:
    """``$DESKORG_CACHE_DIR``, else :func:`user_cache_dir`."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    return user_cache_dir()


#: at most this many embeddings held in memory per cache or encoder (about 1.7 kB each: 85 MB)
MEMORY_TEXTS = 50_000


class BoundedMemory(dict):
    """A dict that forgets its oldest entries beyond ``limit`` (insertion order), so memory stays bounded."""

    def __init__(self, limit: int = MEMORY_TEXTS):
        super().__init__()
        self.limit = limit

    def __setitem__(self, key, value) -> None:
        super().__setitem__(key, value)
        while len(self) > self.limit:
            del self[next(iter(self))]

    def update(self, other=(), **kw) -> None:
        for k, v in dict(other, **kw).items():
            self[k] = v


@functools.lru_cache(maxsize=8)
def _header(n: int) -> bytes:
    """The bytes :func:`numpy.save` writes before a 1-d little-endian float32 array of ``n`` values."""
    import io

    buf = io.BytesIO()
    np.save(buf, np.zeros(n, dtype="<f4"), allow_pickle=False)
    return buf.getvalue()[:len(buf.getvalue()) - 4 * n]


#: one ``os.read`` of this many bytes reads an entry whole (1,664 bytes for 384 numbers; 3,200 for 768)
_READ_SIZE = 1 << 16


def _read_bytes(path: str | os.PathLike) -> bytes | None:
    """The whole file, by ``os.read`` (half the cost of ``open().read()`` for a 1.7 kB entry), or ``None``.

    An entry is one read: a regular file gives fewer bytes than asked for only at its end, so a second read
    to see the end is made only for a file of ``_READ_SIZE`` bytes or more (it was a third of the cost).  A
    short read would in any case give fewer bytes than the header's shape says, which is refused.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    except OSError:
        return None
    try:
        data = os.read(fd, _READ_SIZE)
        if len(data) < _READ_SIZE:
            return data
        chunks = [data]
        while chunk := os.read(fd, _READ_SIZE):
            chunks.append(chunk)
    except OSError:
        return None
    finally:
        os.close(fd)
    return b"".join(chunks)


def _read_vector(path: str | os.PathLike) -> np.ndarray | None:
    """The float32 vector in the ``.npy`` file ``path``, or ``None`` for a missing or unreadable one.

    A file as :meth:`EmbeddingCache.put_many` writes it (numpy's exact header for a 1-d float32 array) is
    read whole and checked byte for byte against that header; any other goes through
    :func:`numpy.load` (parsing the header was most of a cached run's 510 reads).
    """
    data = _read_bytes(path)
    if data is None:
        return None
    if len(data) > 10 and data[:6] == b"\x93NUMPY" and data[6] == 1:
        start = 10 + int.from_bytes(data[8:10], "little")
        n, rest = divmod(len(data) - start, 4)
        if not rest and data[:start] == _header(n):
            return np.frombuffer(data, dtype="<f4", offset=start).astype(np.float32)
    import io

    try:
        v = np.load(io.BytesIO(data), allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    return v if v.ndim == 1 and v.dtype == np.float32 else None


class EmbeddingCache:
    """Embeddings on disk under ``directory/embeddings/<encoder>-<hash[:16]>/``, and in memory once read (the
    :data:`MEMORY_TEXTS` most recent: a file of 20,000 scenarios would otherwise hold a gigabyte of vectors)."""

    def __init__(self, directory: str | os.PathLike | None = None, *, weights_hash: str, encoder: str):
        root = Path(directory) if directory is not None else default_cache_dir()
        self.directory = root / "embeddings" / f"{encoder}-{weights_hash[:16]}"
        self._root = str(self.directory)
        self.weights_hash = weights_hash
        self._memory: dict[str, np.ndarray] = BoundedMemory()
        self._made: set[str] = set()  # folders known to exist (one mkdir per folder, not per entry)

    def _path(self, text: str) -> Path:
        return Path(self._file(text))

    def _file(self, text: str) -> str:
        # a string, not a Path: building 5,000 Paths was a fifth of a cached 96-scenario run's reading
        key = hashlib.sha256(text.encode("utf-8")).hexdigest()
        return f"{self._root}{os.sep}{key[:2]}{os.sep}{key}.npy"

    def get_many(self, texts: Iterable[str]) -> dict[str, np.ndarray]:
        """The cached embedding of each text that has one (texts without one are left out)."""
        found = {}
        for t in texts:
            v = self._memory.get(t)
            if v is None:
                v = _read_vector(self._file(t))
                if v is None:
                    continue
                self._memory[t] = v
            found[t] = v
        return found

    def put_many(self, vectors: Mapping[str, np.ndarray]) -> None:
        """Store each text's embedding (atomically: a temporary file in the same directory, then a rename), as
        :func:`numpy.save` writes it.

        A cache that cannot be written (read-only home, full disk) only costs speed: the vectors stay in memory.
        """
        for t, v in vectors.items():
            v = np.asarray(v, dtype=np.float32)
            self._memory[t] = v
            path = self._file(t)
            folder = os.path.dirname(path)
            try:
                if folder not in self._made:
                    os.makedirs(folder, exist_ok=True)
                    self._made.add(folder)
                fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=".npy")
                try:
                    with os.fdopen(fd, "wb") as f:
                        if v.ndim == 1:
                            f.write(_header(v.size) + v.astype("<f4", copy=False).tobytes())
                        else:
                            np.save(f, v, allow_pickle=False)
                    os.replace(tmp, path)
                except BaseException:
                    Path(tmp).unlink(missing_ok=True)
                    raise
            except OSError:
                self._made.discard(folder)  # the folder may have been removed under us
                continue
