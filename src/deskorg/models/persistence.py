"""The model file format (``docs/model-format.md``): save, load and read the header of a model.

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

Bounds
    Every size read from a file is bounded before it is used: the file, each
    member and each array inside ``arrays.npz`` at most :data:`MAX_MODEL_BYTES`
    (checked against the array headers, so a header claiming a billion rows
    is refused without allocating them), K and the Ks at most
    :data:`~deskorg.models.registry.MAX_K`, no NaN or infinity in
    ``meta.json``.  :func:`save_model` refuses to write a model that
    :func:`load_model` would refuse, so ``train`` never writes an unusable file.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from typing import Any

import numpy as np

from .._version import version as deskorg_version
from ..core.files import atomic_write_bytes
from ..core.reading import listed, read_bytes
from ..errors import InputError, InputTypeError
from .registry import MODELS, make_model, model_name

FORMAT = "deskorg-model"
#: the newest file format this deskorg writes and reads; bump when the layout changes
FORMAT_VERSION = 1
_MEMBERS = {"meta.json", "arrays.npz"}
#: the largest model file, member or inner array read or written (a forest on the bundled 330
#: scenes is ~2 MB; 1 GiB leaves room for large training sets and refuses zip bombs)
MAX_MODEL_BYTES = 1 << 30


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
        raise InputError(f"model {name!r} is not fitted; train it before saving")
    params = model.get_params(deep=False)
    state, arrays = model._to_state()
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    arr_bytes = buf.getvalue()
    if len(arr_bytes) > MAX_MODEL_BYTES:
        # load_model would refuse the file: say so now rather than write something unusable
        raise InputError(f"model {name!r} would be {len(arr_bytes) / 1e6:,.0f} MB, more than the "
                         f"{MAX_MODEL_BYTES / 1e6:,.0f} MB a model file may hold; train on fewer scenes "
                         "(e.g. --person) or with fewer trees (n_estimators)")
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "model": name, "params": params,
            "deskorg_version": deskorg_version(), **_header(model), "state": state,
            "arrays_sha256": hashlib.sha256(arr_bytes).hexdigest()}
    places = getattr(model, "places_", None)
    if places is not None:  # the named places' learner: its examples and its rule per place (JSON)
        meta["places"] = places.to_state()
    try:
        meta_text = json.dumps(meta, indent=1, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise InputError(f"model {name!r}: its parameters or state cannot be stored as JSON ({e})") from None
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("meta.json", meta_text)
        z.writestr("arrays.npz", arr_bytes)
    return out.getvalue()


def save_model(model, path: str | os.PathLike) -> None:
    """Write a fitted model to ``path`` (atomically; see ``docs/model-format.md``).

    The model first, then the path (as ``write_scenes(scenes, path)``); the other order is an
    :class:`~deskorg.errors.InputTypeError` (a ``TypeError``) that says so.
    """
    if isinstance(model, (str, bytes, os.PathLike)) and not isinstance(path, (str, bytes, os.PathLike)):
        raise InputTypeError("save_model(model, path): the model comes first, then the path "
                        f"(got a path, {model!r}, first)")
    atomic_write_bytes(path, model_bytes(model))


def read_meta(path: str | os.PathLike) -> dict[str, Any]:
    """The header of a model file (without loading the model); ``ValueError`` when it is not one."""
    return _open(path)[0]


def _reject_constant(name: str):
    raise InputError(f"meta.json holds {name}, expected finite numbers")


def _model_read_error(problems) -> InputError:
    return InputError(str(problems[0]))


def _open(path) -> tuple[dict[str, Any], bytes]:
    # the shared reader: a device, FIFO or directory is refused before any read, the size while reading
    data, where = read_bytes(path, "a deskorg model file", _model_read_error, max_bytes=MAX_MODEL_BYTES + (1 << 20))
    # zipfile raises many kinds of error on a damaged archive (BadZipFile, ValueError, zlib.error,
    # struct.error, EOFError...): any of them while reading it means the same thing
    try:
        z = zipfile.ZipFile(io.BytesIO(data))
        infos = z.infolist()
    except Exception:
        raise InputError(f"{where}: not a deskorg model file (not a zip archive)") from None
    names = {i.filename for i in infos}
    if names != _MEMBERS or len(infos) != len(_MEMBERS):
        raise InputError(f"{where}: not a deskorg model file (members {listed(sorted(names)) or 'none'}, "
                         f"expected {', '.join(sorted(_MEMBERS))})")
    for info in infos:
        if info.file_size > MAX_MODEL_BYTES:
            raise InputError(f"{where}: member {info.filename} is implausibly large ({info.file_size:,} bytes, "
                             f"at most {MAX_MODEL_BYTES:,})")
    try:
        meta_raw = z.read("meta.json")
        arr_bytes = z.read("arrays.npz")
    except Exception as e:
        raise InputError(f"{where}: damaged model file (its zip archive cannot be read: {e})") from None
    try:
        meta = json.loads(meta_raw.decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"{where}: damaged model file (meta.json is not valid JSON: {e})") from None
    except ValueError as e:
        raise InputError(f"{where}: damaged model file ({e})") from None
    except RecursionError:
        raise InputError(f"{where}: damaged model file (meta.json nested too deeply)") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise InputError(f"{where}: not a deskorg model file (meta.json has no format {FORMAT!r})")
    ver = meta.get("format_version")
    if isinstance(ver, bool) or not isinstance(ver, int) or ver < 1:
        raise InputError(f"{where}: damaged model file (format_version {ver!r} is not a positive integer)")
    if ver > FORMAT_VERSION:
        raise InputError(f"{where}: written by a newer deskorg ({meta.get('deskorg_version', '?')}, model format "
                         f"{ver}); this deskorg ({deskorg_version()}) reads format {FORMAT_VERSION} and older: "
                         "upgrade deskorg")
    if hashlib.sha256(arr_bytes).hexdigest() != meta.get("arrays_sha256"):
        raise InputError(f"{where}: damaged or modified model file (arrays.npz does not match its recorded SHA-256)")
    return meta, arr_bytes


def _arrays(arr_bytes: bytes) -> dict[str, np.ndarray]:
    """The arrays of an ``arrays.npz`` member, each header checked against its data before reading.

    A header claiming more elements than the member holds, a member name with
    a path in it, an object dtype or a member that inflates past the bound
    raise ``ValueError`` without allocating anything large.
    """
    fmt = np.lib.format
    out: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(io.BytesIO(arr_bytes)) as z:
        infos = z.infolist()
        if sum(i.file_size for i in infos) > MAX_MODEL_BYTES:
            raise InputError(f"arrays.npz inflates past {MAX_MODEL_BYTES:,} bytes")
        for info in infos:
            name = info.filename
            if not name.endswith(".npy") or "/" in name or "\\" in name or name.startswith(".") or len(name) > 200:
                raise InputError(f"arrays.npz member {name[:60]!r} is not a plain NAME.npy array")
            key = name[:-4]
            if key in out:
                raise InputError(f"arrays.npz holds array {key!r} twice")
            with z.open(info) as fh:
                version = fmt.read_magic(fh)
                if version not in ((1, 0), (2, 0), (3, 0)):
                    raise InputError(f"array {key} has an unknown .npy version {version}")
                reader = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
                shape, fortran, dtype = reader(fh, max_header_size=10_000)
                if dtype.hasobject:
                    raise InputError(f"array {key} holds Python objects, expected numbers")
                n_items = 1
                for d in shape:
                    n_items *= int(d)
                claimed = n_items * dtype.itemsize
                if claimed > info.file_size:
                    raise InputError(f"array {key} claims shape {tuple(shape)} ({claimed:,} bytes) but its member "
                                     f"holds {info.file_size:,} bytes")
            with z.open(info) as fh:
                out[key] = fmt.read_array(fh, allow_pickle=False)
    return out


def load_model(path: str | os.PathLike):
    """Read a model written by :func:`save_model`; raises ``ValueError`` saying what is wrong with the file."""
    where = str(path)
    meta, arr_bytes = _open(path)
    name = meta.get("model")
    if not isinstance(name, str) or name not in MODELS:
        raise InputError(f"{where}: model {name!r} is not known to this deskorg; expected one of {', '.join(MODELS)}")
    params = meta.get("params")
    if not isinstance(params, dict):
        raise InputError(f"{where}: damaged model file (params is not an object)")
    try:
        model = make_model(name, **params)
        arrays = _arrays(arr_bytes)
        state = meta.get("state")
        if not isinstance(state, dict):  # every model's hook reads its state as an object
            raise InputError("state is not an object")
        model._from_state(state, arrays)
        places = meta.get("places")
        if places is not None:
            from ..semantic.desk import DeskPlacer

            model.places_ = DeskPlacer.from_state(places)
        else:
            model.places_ = None
    except Exception as e:  # anything a damaged state or archive raises; never a traceback
        msg = e.args[0] if e.args else type(e).__name__
        raise InputError(f"{where}: damaged model file ({msg})") from None
    return model
