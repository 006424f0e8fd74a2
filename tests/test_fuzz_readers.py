"""Property-based fuzzing of every reader deskorg has (issue 16).

Each strategy mutates a valid input -- a value swapped for one of another type
or at or past its domain's edge (NaN, infinities, huge numbers, unicode), a
key dropped, duplicated or misspelt, the text truncated -- and checks one
invariant: the reader either raises its own located error (a ValueError
subclass whose message names the file), or accepts the input and the result
round-trips.  Never another exception.
"""

from __future__ import annotations

import io
import json
import warnings
import zipfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deskorg.core.catalogue import load_catalogue
from deskorg.core.reading import InputWarning
from deskorg.core.scenefile import SceneFileError, dumps_scene, parse_scenes
from deskorg.datasets.simulate import simulate_synthetic
from deskorg.mln.parse import MLNParseError, parse_db, parse_mln
from deskorg.perceive.haptics import parse_measurements

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

ODD_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**30, 10**30),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 0.0, -0.0, 5e-324, 0, -1, 7, 8]),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["", " ", "red", "RED", "my cup", "é", "\u202e", "\x00", "1 2", "NONE", "IN"]),
    # issue 24: past a float, past Python's 4,300-digit int limit, a lone surrogate, a line separator
    st.sampled_from([10**400, -10**4000, "\ud800", "a\u2028b", "\x85"]),
    st.lists(st.integers(-2, 2), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def _valid_scene_dict() -> dict:
    return json.loads(dumps_scene(simulate_synthetic(1, seed=5)[0]))


@st.composite
def mutated_scene_line(draw) -> str:
    raw = _valid_scene_dict()
    for _ in range(draw(st.integers(1, 3))):
        target = draw(st.sampled_from(["scene", "object", "desk", "relations", "drop", "rename"]))
        if target == "scene":
            raw[draw(st.sampled_from(["scene", "person", "objects", "desk", "relations"]))] = draw(ODD_VALUES)
        elif target == "object" and isinstance(raw.get("objects"), list) and raw["objects"]:
            o = draw(st.sampled_from(raw["objects"]))
            if isinstance(o, dict):
                key = draw(st.sampled_from(["id", "name", "color", "shape", "size", "weight", "rigidity",
                                            "utility", "x", "y", "w", "d", "h", "mass", "polygon"]))
                o[key] = draw(ODD_VALUES)
        elif target == "desk" and isinstance(raw.get("desk"), dict):
            raw["desk"][draw(st.sampled_from(["width", "depth"]))] = draw(ODD_VALUES)
        elif target == "relations" and isinstance(raw.get("relations"), dict):
            rel = raw["relations"]
            part = draw(st.sampled_from(["quad", "dir"]))
            if isinstance(rel.get(part), dict) and rel[part]:
                k = draw(st.sampled_from(sorted(rel[part])))
                if draw(st.booleans()):
                    rel[part][k] = draw(ODD_VALUES)
                else:
                    del rel[part][k]
        elif target == "drop" and isinstance(raw.get("objects"), list) and raw["objects"]:
            o = raw["objects"][0]
            if isinstance(o, dict) and o:
                del o[draw(st.sampled_from(sorted(o)))]
        elif target == "rename":
            o = raw["objects"][0] if isinstance(raw.get("objects"), list) and raw["objects"] else raw
            if isinstance(o, dict) and o:
                k = draw(st.sampled_from(sorted(o)))
                o[k + draw(st.sampled_from(["_", "s", "u", " "]))] = o.pop(k)
    text = json.dumps(raw, allow_nan=True)
    cut = draw(st.one_of(st.none(), st.integers(0, len(text))))
    return text if cut is None else text[:cut]


def _check_located(err: Exception, file: str) -> None:
    assert str(err).strip(), "an error must say what is wrong"
    for line in str(err).splitlines():
        assert line.startswith(file), f"unlocated problem: {line}"


@FUZZ
@given(mutated_scene_line())
def test_scene_reader_refuses_with_located_errors_or_round_trips(line):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        try:
            scenes = parse_scenes([line], "fuzz.jsonl")
        except SceneFileError as e:
            _check_located(e, "fuzz.jsonl")
            return
        again = parse_scenes([dumps_scene(s) for s in scenes], "again.jsonl")
    assert again == scenes
    assert [dumps_scene(s) for s in again] == [dumps_scene(s) for s in scenes]


@FUZZ
@given(st.binary(max_size=300))
def test_scene_reader_on_random_bytes(tmp_path_factory, data):
    from deskorg.core.scenefile import read_scenes

    p = tmp_path_factory.mktemp("fz") / "bytes.jsonl"
    p.write_bytes(data)
    try:
        read_scenes(p)
    except SceneFileError as e:
        _check_located(e, str(p))


@FUZZ
@given(st.data())
def test_catalogue_reader(tmp_path_factory, data):
    cat = {"objects": [json.loads(json.dumps(o)) for o in
                       json.loads(dumps_scene(simulate_synthetic(1, seed=5)[0]))["objects"][:3]]}
    for o in cat["objects"]:
        o.pop("x", None), o.pop("y", None)
    o = data.draw(st.sampled_from(cat["objects"]))
    o[data.draw(st.sampled_from(["id", "utility", "w", "d", "container", "upright", "color"]))] = data.draw(ODD_VALUES)
    p = tmp_path_factory.mktemp("cat") / "cat.json"
    p.write_text(json.dumps(cat, allow_nan=True))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        try:
            items = load_catalogue(p)
        except SceneFileError as e:
            _check_located(e, str(p))
            return
    assert len(items) == 3


CSV_CELLS = st.one_of(st.sampled_from(["", "0", "-1", "nan", "inf", "1e308", "0.2", "heavy", "light", "x",
                                       '"', '""', ",", "\n", "é", "1,2"]), st.text(max_size=6))


@FUZZ
@given(st.lists(st.lists(CSV_CELLS, min_size=1, max_size=6), min_size=1, max_size=5),
       st.lists(st.sampled_from(["scene", "id", "name", "force_n", "displacement_mm", "stiffness_n_per_mm",
                                 "mass_kg", "judgment", "colour", "id"]), min_size=1, max_size=6))
def test_haptics_csv_reader(rows, header):
    text = ",".join(header) + "\n" + "\n".join(",".join(r) for r in rows) + "\n"
    try:
        out = parse_measurements(text, "fuzz.csv")
    except SceneFileError as e:
        _check_located(e, "fuzz.csv")
        return
    assert all(m.id or m.name for m in out)


MLN_TOKENS = st.sampled_from(["color = {red, blue}", "quad(obj, q!)", "color(obj, color)", "q = {Q1, Q2}",
                              "1.5 color(?o, +?c) ^ quad(?o, +?q)", "color(?o, red).", "/*", "*/", "//", "1e308",
                              "nan", "inf", "?x", "+?", "(", ")", "^", "v", "=>", "<=>", "!", "---", "=", "{", "}",
                              ",", ".", '"', "é", "\n"])


@FUZZ
@given(st.lists(MLN_TOKENS, max_size=20))
def test_mln_and_db_readers(tokens):
    text = " ".join(tokens)
    try:
        mln = parse_mln(text, "fuzz.mln")
    except MLNParseError as e:
        assert str(e).startswith("fuzz.mln:")
        return
    again = parse_mln(mln.text(), "again.mln") if hasattr(mln, "text") else mln
    assert len(again.formulas) == len(mln.formulas)
    try:
        parse_db(text, mln, "fuzz.db")
    except MLNParseError as e:
        assert str(e).startswith("fuzz.db:")


# ---------------------------------------------------------------------------------------- COCO
cv2 = None
try:  # the vision extra is optional
    import cv2  # noqa: F401
except ImportError:  # pragma: no cover
    pass


@pytest.mark.skipif(cv2 is None, reason="needs the vision extra")
@FUZZ
@given(st.data())
def test_coco_detections_reader(tmp_path_factory, data):
    from deskorg.perceive.coco import DetectionError, load_detections

    det = {"image_id": 1, "category_id": 1, "score": 0.9, "segmentation": [[10, 10, 40, 10, 40, 40, 10, 40]]}
    key = data.draw(st.sampled_from(["image_id", "category_id", "score", "segmentation"]))
    det[key] = data.draw(st.one_of(ODD_VALUES, st.just({"size": [100, 100], "counts": "x"}),
                                   st.just({"size": [1e9, 1], "counts": [0]})))
    doc = data.draw(st.sampled_from(["list", "dataset"]))
    body = [det] if doc == "list" else {"annotations": [det], "categories": [{"id": data.draw(ODD_VALUES),
                                                                                "name": "cup"}]}
    p = tmp_path_factory.mktemp("coco") / "d.json"
    p.write_text(json.dumps(body, allow_nan=True))
    try:
        load_detections(p, (100, 100))
    except DetectionError as e:
        assert str(p) in str(e)


# ---------------------------------------------------------------------------------------- model files
@pytest.fixture(scope="module")
def model_bytes():
    from deskorg.datasets.study import load_study
    from deskorg.models.persistence import model_bytes
    from deskorg.models.registry import make_model

    return model_bytes(make_model("forest", modalities="V", n_estimators=2).fit(load_study()[:20]))


@FUZZ
@given(st.data())
def test_model_reader_on_truncated_flipped_and_rezipped_files(model_bytes, tmp_path_factory, data):
    from deskorg.models.persistence import load_model

    how = data.draw(st.sampled_from(["truncate", "flip", "random", "meta"]))
    blob = bytearray(model_bytes)
    if how == "truncate":
        blob = blob[:data.draw(st.integers(0, len(blob) - 1))]
    elif how == "flip":
        for _ in range(data.draw(st.integers(1, 4))):
            i = data.draw(st.integers(0, len(blob) - 1))
            blob[i] ^= data.draw(st.integers(1, 255))
    elif how == "random":
        blob = bytearray(data.draw(st.binary(max_size=400)))
    else:  # a meta.json field replaced: types, NaN/inf, huge numbers, a newer format
        with zipfile.ZipFile(io.BytesIO(bytes(blob))) as z:
            meta, arr = json.loads(z.read("meta.json")), z.read("arrays.npz")
        part = data.draw(st.sampled_from(["top", "state", "params"]))
        target = meta if part == "top" else meta[part]
        key = data.draw(st.sampled_from(sorted(target)))
        target[key] = data.draw(st.one_of(ODD_VALUES, st.just(10**30), st.just(2)))
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w") as z:
            z.writestr("meta.json", json.dumps(meta, allow_nan=True))
            z.writestr("arrays.npz", arr)
        blob = bytearray(out.getvalue())
    p = tmp_path_factory.mktemp("model") / "m.deskorg"
    p.write_bytes(bytes(blob))
    try:
        m = load_model(p)
    except ValueError as e:
        assert str(e).startswith(str(p))
        return
    assert hasattr(m, "n_scenes_")  # accepted: a usable, fitted model
