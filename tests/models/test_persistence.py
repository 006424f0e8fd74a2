"""Issue 16: every size read from a model file is bounded; what train writes, organize reads."""

from __future__ import annotations

import hashlib
import io
import json
import time
import zipfile

import numpy as np
import pytest

import deskorg
from deskorg.datasets.study import load_study
from deskorg.models import persistence
from deskorg.models.registry import k_range, make_model


@pytest.fixture(scope="module")
def study():
    return load_study()


@pytest.fixture
def saved(tmp_path, study):
    path = tmp_path / "m.deskorg"
    persistence.save_model(make_model("forest", modalities="V").fit(study[:30]), path)
    return path


def _parts(path):
    with zipfile.ZipFile(path) as z:
        return z.read("meta.json").decode(), z.read("arrays.npz")


def _write(path, meta_text: str, arr: bytes, fix_sha: bool = True):
    if fix_sha:
        meta = json.loads(meta_text)
        meta["arrays_sha256"] = hashlib.sha256(arr).hexdigest()
        meta_text = json.dumps(meta).replace('"__INF__"', "Infinity")
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("meta.json", meta_text)
        z.writestr("arrays.npz", arr)


def _arrays(arr: bytes) -> dict:
    with np.load(io.BytesIO(arr)) as npz:
        return {k: npz[k] for k in npz.files}


def _npz(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def test_public_api_still_loads_and_saves_through_persistence(saved):
    assert deskorg.load_model is persistence.load_model and deskorg.save_model is persistence.save_model
    with pytest.warns(DeprecationWarning, match="moved to deskorg.models.persistence.load_model"):
        from deskorg.models.registry import load_model  # the old import path keeps working, for one release

    assert load_model is persistence.load_model
    assert k_range(load_model(saved)) == (7, 7)
    assert k_range(make_model("forest-anyk"))[0] == 1


@pytest.mark.parametrize("where", ["state", "top"])
def test_n_scenes_infinity_is_a_damaged_file_not_a_traceback(saved, where):
    meta_text, arr = _parts(saved)
    meta = json.loads(meta_text)
    if where == "state":
        meta["state"]["n_scenes"] = "__INF__"
    else:
        meta["k"] = "__INF__"
    _write(saved, json.dumps(meta), arr)
    with pytest.raises(ValueError, match="damaged model file .*NaN|Infinity|finite"):
        persistence.load_model(saved)


def test_huge_k_is_refused_at_once(saved):
    meta_text, arr = _parts(saved)
    meta = json.loads(meta_text)
    meta["state"]["k"] = 10**30
    _write(saved, json.dumps(meta), arr)
    t = time.perf_counter()
    with pytest.raises(ValueError, match="more objects than a scene may have"):
        persistence.load_model(saved)
    assert time.perf_counter() - t < 5  # a bound, not a benchmark: 10**30 used to allocate for 27 s


def test_npz_header_claiming_a_billion_rows_is_refused_without_allocating(saved):
    meta_text, arr = _parts(saved)
    arrays = _arrays(arr)
    good = _npz(arrays)
    # rewrite the quad_value member's .npy header to claim a (1e9, 1000) float64 array
    src = zipfile.ZipFile(io.BytesIO(good))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "quad_value.npy":
                hdr = {"descr": "<f8", "fortran_order": False, "shape": (10**9, 1000)}
                buf = io.BytesIO()
                np.lib.format.write_array_header_1_0(buf, hdr)
                data = buf.getvalue() + b"\0" * 64
            z.writestr(info.filename, data)
    _write(saved, meta_text, out.getvalue())
    with pytest.raises(ValueError, match=r"quad_value claims shape \(1000000000, 1000\)"):
        persistence.load_model(saved)


def test_inner_npz_that_inflates_past_the_bound_is_refused(saved, monkeypatch):
    meta_text, arr = _parts(saved)
    arrays = _arrays(arr)
    arrays["pad"] = np.zeros(2_000_000, np.uint8)  # 2 MB of zeros: a small file, a big member
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    _write(saved, meta_text, buf.getvalue())
    assert saved.stat().st_size < 1_000_000  # the file is under the bound; its inner member is not
    monkeypatch.setattr(persistence, "MAX_MODEL_BYTES", 1_000_000)
    with pytest.raises(ValueError, match="inflates past 1,000,000 bytes"):
        persistence.load_model(saved)


@pytest.mark.parametrize("name", ["../evil.npy", "sub/quad_value.npy", "quad_value.pkl"])
def test_path_traversal_or_odd_member_names_in_the_npz_are_refused(saved, name):
    meta_text, arr = _parts(saved)
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(arr)) as src, zipfile.ZipFile(out, "w") as z:
        for info in src.infolist():
            z.writestr(info.filename, src.read(info))
        z.writestr(name, src.read("quad_value.npy"))
    _write(saved, meta_text, out.getvalue())
    with pytest.raises(ValueError, match="is not a plain NAME.npy array"):
        persistence.load_model(saved)


@pytest.mark.parametrize("corrupt, msg", [
    (lambda a: a["quad_threshold"].__setitem__(np.flatnonzero(a["quad_feature"] >= 0)[0], np.nan),
     "NaN or infinite split thresholds"),
    (lambda a: a["rel_value"].__setitem__(np.flatnonzero(a["rel_feature"] < 0)[0], 0.0),
     "all zero"),
])
def test_nan_thresholds_and_all_zero_leaves_are_refused(saved, corrupt, msg):
    meta_text, arr = _parts(saved)
    arrays = _arrays(arr)
    corrupt(arrays)
    _write(saved, meta_text, _npz(arrays))
    with pytest.raises(ValueError, match=msg):
        persistence.load_model(saved)


def test_forests_of_different_tree_counts_are_refused_naming_file_and_field(saved):
    meta_text, arr = _parts(saved)
    arrays = _arrays(arr)
    n = len(arrays["quad_roots"])
    arrays["quad_roots"] = arrays["quad_roots"][:n - 1]  # still a valid forest: its last tree dropped
    _write(saved, meta_text, _npz(arrays))
    with pytest.raises(ValueError, match=rf"{saved.name}.*quad_roots holds {n - 1} trees but rel_roots {n}"):
        persistence.load_model(saved)


def test_save_refuses_a_model_load_would_refuse(tmp_path, study, monkeypatch):
    m = make_model("forest", modalities="V").fit(study[:30])
    monkeypatch.setattr(persistence, "MAX_MODEL_BYTES", 1000)
    out = tmp_path / "m.deskorg"
    with pytest.raises(ValueError, match="more than the 0 MB a model file may hold; train on fewer scenes"):
        persistence.save_model(m, out)
    assert not out.exists()
