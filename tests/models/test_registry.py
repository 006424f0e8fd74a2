"""The model registry and the safe, versioned model file format."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from deskorg.datasets.study import load_study
from deskorg.models import registry as models
from deskorg.models.persistence import FORMAT_VERSION, load_model, read_meta, save_model
from deskorg.models.registry import MODEL_NAMES, make_model


@pytest.fixture(scope="module")
def study():
    return load_study()


def test_registry_names_and_make_model():
    assert MODEL_NAMES[:4] == ("forest", "forest-anyk", "random", "mln")  # registration order, which --help shows
    for name in MODEL_NAMES:  # every entry resolves to a class whose name maps back to the entry
        assert models.model_name(models.model_class(name)()) == name
    m = make_model("forest", modalities="HV", random_state=3)
    assert m.get_params()["modalities"] == "HV" and m.get_params()["random_state"] == 3
    with pytest.raises(ValueError, match="model 'tree' is not known; expected one of forest, forest-anyk"):
        make_model("tree")
    with pytest.raises(ValueError, match="no parameter depth"):
        make_model("forest", depth=3)


def test_a_model_registered_after_import_is_named_made_and_listed(monkeypatch):
    from deskorg.models.random import RandomOrganizer

    class Mine(RandomOrganizer):
        pass

    monkeypatch.setitem(models.MODELS, "mine", Mine)
    assert models.MODEL_NAMES[-1] == "mine" and models.model_names()[-1] == "mine"
    assert type(make_model("mine")) is Mine and models.model_name(Mine()) == "mine"


@pytest.mark.parametrize("name", ["forest", "forest-anyk", "random"])
def test_round_trip_predicts_exactly_the_same(tmp_path, study, name):
    m = make_model(name, modalities="HUV", random_state=1).fit(study[:30])
    path = tmp_path / "m.deskorg"
    save_model(m, path)
    back = load_model(path)
    assert type(back) is type(m) and back.get_params() == m.get_params()
    for a, b in zip(m.predict_proba(study[30:40]), back.predict_proba(study[30:40])):
        np.testing.assert_array_equal(a.quad, b.quad)
        np.testing.assert_array_equal(a.dir, b.dir)
    meta = read_meta(path)
    assert meta["model"] == name and meta["format_version"] == FORMAT_VERSION
    assert meta["modalities"] == "HUV" and meta["fingerprint"] == m.fingerprint_
    assert meta["deskorg_version"]
    if name == "forest":
        assert meta["k"] == 7 and meta["feature_names"][0] == "self:color=red"


def _rewrite(path, meta_fn=None, arrays_fn=None):
    with zipfile.ZipFile(path) as z:
        meta, arr = json.loads(z.read("meta.json")), z.read("arrays.npz")
    if meta_fn:
        meta_fn(meta)
    if arrays_fn:
        with np.load(io.BytesIO(arr)) as npz:
            arrays = {k: npz[k] for k in npz.files}
        arrays_fn(arrays)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        arr = buf.getvalue()
        meta["arrays_sha256"] = __import__("hashlib").sha256(arr).hexdigest()
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("meta.json", json.dumps(meta))
        z.writestr("arrays.npz", arr)


@pytest.fixture
def saved(tmp_path, study):
    path = tmp_path / "m.deskorg"
    save_model(make_model("forest", modalities="V").fit(study[:30]), path)
    return path


def test_newer_format_is_refused_with_advice(saved):
    _rewrite(saved, meta_fn=lambda m: m.update(format_version=FORMAT_VERSION + 1))
    with pytest.raises(ValueError, match="written by a newer deskorg.*upgrade deskorg"):
        load_model(saved)


def test_modified_arrays_are_detected(saved):
    data = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as z:
        meta, arr = z.read("meta.json"), bytearray(z.read("arrays.npz"))
    arr[-40] ^= 0xFF
    with zipfile.ZipFile(saved, "w") as z:
        z.writestr("meta.json", meta)
        z.writestr("arrays.npz", bytes(arr))
    assert saved.read_bytes() != bytes(data)
    with pytest.raises(ValueError, match="damaged or modified model file"):
        load_model(saved)


def test_tree_that_would_loop_or_run_out_of_range_is_refused(saved):
    def corrupt(arrays):
        left = arrays["quad_left"]
        split = np.flatnonzero(arrays["quad_feature"] >= 0)
        left[split[3]] = 0  # points back to the root: traversal could loop
    _rewrite(saved, arrays_fn=corrupt)
    with pytest.raises(ValueError, match="damaged model file .*not a valid tree"):
        load_model(saved)


def test_feature_beyond_the_encoding_is_refused(saved):
    def corrupt(arrays):
        f = arrays["quad_feature"]
        f[np.flatnonzero(f >= 0)[0]] = 10_000
    _rewrite(saved, arrays_fn=corrupt)
    with pytest.raises(ValueError, match="beyond the"):
        load_model(saved)


class _Trap:
    """Unpickling this would create the file ``path``: proof that a loader ran pickled code."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_pickled_arrays_are_never_unpickled(saved, tmp_path):
    marker = tmp_path / "pwned"
    _rewrite(saved, arrays_fn=lambda a: a.update(quad_value=np.array([_Trap(marker)], dtype=object)))
    with pytest.raises(ValueError, match="damaged model file"):
        load_model(saved)
    assert not marker.exists()


def test_files_that_are_not_models(tmp_path):
    p = tmp_path / "x"
    p.write_bytes(b"\x80\x04 this is a pickle, say")
    with pytest.raises(ValueError, match="not a deskorg model file \\(not a zip archive\\)"):
        load_model(p)
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("model.pkl", b"")
    with pytest.raises(ValueError, match="members model.pkl, expected arrays.npz, meta.json"):
        load_model(p)
    with pytest.raises(ValueError, match="missing: file not found, expected a deskorg model file"):
        load_model(tmp_path / "missing")


def test_unknown_model_name_in_file(saved):
    _rewrite(saved, meta_fn=lambda m: m.update(model="svm"))
    with pytest.raises(ValueError, match="model 'svm' is not known to this deskorg"):
        load_model(saved)


def test_unfitted_model_cannot_be_saved(tmp_path):
    with pytest.raises(ValueError, match="not fitted"):
        save_model(make_model("forest"), tmp_path / "m")
    assert not (tmp_path / "m").exists()


def test_state_that_is_not_an_object_is_refused(saved):
    _rewrite(saved, meta_fn=lambda m: m.update(state=[1, 2]))
    with pytest.raises(ValueError, match=r"damaged model file \(state is not an object\)"):
        load_model(saved)
