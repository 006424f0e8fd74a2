"""The model registry and the model file format (``docs/model-format.md``).

Registry
    :data:`MODELS` is a plain dict ``name -> estimator class``; adding a model is
    one line (``"mln": MLNOrganizer``).  :func:`make_model` builds one by name.

Persistence hook (every registered class implements it)
    ``model._to_state() -> (state, arrays)``: ``state`` a JSON-serialisable dict
    of the learned state, ``arrays`` a dict ``name -> numpy array`` (numeric
    dtypes only: they are stored with ``allow_pickle=False``).
    ``model._from_state(state, arrays) -> None``: called on a fresh, unfitted
    instance made by ``make_model(name, **params)``; sets the learned
    (trailing-underscore) attributes and raises ``ValueError`` when the state is
    inconsistent.  Optional attributes the file's header records when present:
    ``modalities_``, ``k_`` (the K a fixed-K model accepts), ``ks_`` (the Ks
    it was trained on), ``fingerprint_`` (:func:`deskorg.models.features.fingerprint`
    of the training scenes), ``feature_names_``.

File
    A zip archive with exactly two members: ``meta.json`` (format name and
    version, model name, hyper-parameters, the header fields above, deskorg
    version, learned state, SHA-256 of the arrays member) and ``arrays.npz``.
    Nothing is ever unpickled, so a file from an untrusted source cannot run
    code; every loaded array is checked by the model's ``_from_state``.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from typing import Any

import numpy as np

from ..core.files import atomic_write_bytes
from ..mln import MLNOrganizer
from .forest import AnyKForestOrganizer, ForestOrganizer
from .random import RandomOrganizer

#: model name -> estimator class (all follow the organizer interface; see the module docstring)
MODELS: dict[str, type] = {
    "forest": ForestOrganizer,
    "forest-anyk": AnyKForestOrganizer,
    "random": RandomOrganizer,
    "mln": MLNOrganizer,
}

FORMAT = "deskorg-model"
#: the newest file format this deskorg writes and reads; bump when the layout changes
FORMAT_VERSION = 1
_MEMBERS = {"meta.json", "arrays.npz"}
_MAX_MEMBER_BYTES = 1 << 30  # refuse absurd (zip-bomb) members before reading them


def __getattr__(name: str):
    # MODEL_NAMES follows MODELS even when a model is registered after import.
    if name == "MODEL_NAMES":
        return tuple(MODELS)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def model_names() -> tuple[str, ...]:
    """The registered model names, in registration order."""
    return tuple(MODELS)


def make_model(name: str, **params: Any):
    """A new, unfitted model by registry name; ``params`` are its hyper-parameters.

    Raises ``ValueError`` naming the unknown model or parameter.
    """
    if name not in MODELS:
        raise ValueError(f"model {name!r} is not known; expected one of {', '.join(MODELS)}")
    cls = MODELS[name]
    valid = set(cls().get_params(deep=False))
    bad = sorted(set(params) - valid)
    if bad:
        raise ValueError(f"model {name!r}: no parameter {', '.join(bad)}; "
                         f"its parameters are {', '.join(sorted(valid))}")
    return cls(**params)


def model_name(model) -> str:
    """The registry name of ``model``'s class; ``ValueError`` for an unregistered class."""
    for name, cls in MODELS.items():
        if type(model) is cls:
            return name
    raise ValueError(f"{type(model).__name__} is not a registered model ({', '.join(MODELS)})")


def _version() -> str:
    from .. import __version__
    return __version__


def _header(model) -> dict[str, Any]:
    out = {}
    for key in ("modalities_", "k_", "ks_", "fingerprint_", "feature_names_"):
        v = getattr(model, key, None)
        if v is not None:
            out[key.rstrip("_")] = list(v) if isinstance(v, (tuple, list)) else v
    return out


def model_bytes(model) -> bytes:
    """``model`` (fitted) in the model file format."""
    name = model_name(model)
    if not hasattr(model, "n_scenes_"):
        raise ValueError(f"model {name!r} is not fitted; train it before saving")
    params = model.get_params(deep=False)
    state, arrays = model._to_state()
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    arr_bytes = buf.getvalue()
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "model": name, "params": params,
            "deskorg_version": _version(), **_header(model), "state": state,
            "arrays_sha256": hashlib.sha256(arr_bytes).hexdigest()}
    try:
        meta_text = json.dumps(meta, indent=1, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ValueError(f"model {name!r}: its parameters or state cannot be stored as JSON ({e})") from None
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("meta.json", meta_text)
        z.writestr("arrays.npz", arr_bytes)
    return out.getvalue()


def save_model(model, path: str | os.PathLike) -> None:
    """Write a fitted model to ``path`` (atomically; see ``docs/model-format.md``)."""
    atomic_write_bytes(path, model_bytes(model))


def read_meta(path: str | os.PathLike) -> dict[str, Any]:
    """The header of a model file (without loading the model); ``ValueError`` when it is not one."""
    return _open(path)[0]


def _open(path) -> tuple[dict[str, Any], bytes]:
    where = str(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        raise ValueError(f"{where}: model file not found") from None
    except IsADirectoryError:
        raise ValueError(f"{where}: is a directory, expected a model file") from None
    try:
        z = zipfile.ZipFile(io.BytesIO(data))
        names = set(z.namelist())
        if names != _MEMBERS:
            raise ValueError(f"{where}: not a deskorg model file (members {', '.join(sorted(names)) or 'none'}, "
                             f"expected {', '.join(sorted(_MEMBERS))})")
        for info in z.infolist():
            if info.file_size > _MAX_MEMBER_BYTES:
                raise ValueError(f"{where}: member {info.filename} is implausibly large ({info.file_size} bytes)")
        meta_raw = z.read("meta.json")
        arr_bytes = z.read("arrays.npz")
    except zipfile.BadZipFile:
        raise ValueError(f"{where}: not a deskorg model file (not a zip archive)") from None
    try:
        meta = json.loads(meta_raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{where}: damaged model file (meta.json is not valid JSON: {e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError(f"{where}: not a deskorg model file (meta.json has no format {FORMAT!r})")
    ver = meta.get("format_version")
    if isinstance(ver, bool) or not isinstance(ver, int) or ver < 1:
        raise ValueError(f"{where}: damaged model file (format_version {ver!r} is not a positive integer)")
    if ver > FORMAT_VERSION:
        raise ValueError(f"{where}: written by a newer deskorg ({meta.get('deskorg_version', '?')}, model format "
                         f"{ver}); this deskorg ({_version()}) reads format {FORMAT_VERSION} and older: "
                         "upgrade deskorg")
    if hashlib.sha256(arr_bytes).hexdigest() != meta.get("arrays_sha256"):
        raise ValueError(f"{where}: damaged or modified model file (arrays.npz does not match its recorded SHA-256)")
    return meta, arr_bytes


def load_model(path: str | os.PathLike):
    """Read a model written by :func:`save_model`; raises ``ValueError`` saying what is wrong with the file."""
    where = str(path)
    meta, arr_bytes = _open(path)
    name = meta.get("model")
    if name not in MODELS:
        raise ValueError(f"{where}: model {name!r} is not known to this deskorg; expected one of {', '.join(MODELS)}")
    params = meta.get("params")
    if not isinstance(params, dict):
        raise ValueError(f"{where}: damaged model file (params is not an object)")
    try:
        model = make_model(name, **params)
        with np.load(io.BytesIO(arr_bytes), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        state = meta.get("state")
        if not isinstance(state, dict):  # every model's hook reads its state as an object
            raise ValueError("state is not an object")
        model._from_state(state, arrays)
    except (ValueError, KeyError, TypeError, IndexError, zipfile.BadZipFile, OSError) as e:
        msg = e.args[0] if e.args else type(e).__name__
        raise ValueError(f"{where}: damaged model file ({msg})") from None
    return model
