"""Issue 24, messages: every CLI reader, given every input of a hostile corpus, refuses it with exit 2 and a
message that names the file it refused (and, for a problem inside a line-based text, the line), says what
was expected, and shows no traceback.

The corpus: what any reader may meet (a missing file, a directory, a FIFO, NUL bytes, Latin-1 text, a
truncated line) and, per format, inputs of the right shape with one bad value (an integer past a float, a
lone surrogate, a value of the wrong type, an unknown name)."""

from __future__ import annotations

import json
import os
import re
import threading

import pytest
from click.testing import CliRunner

from deskorg.cli import main
from deskorg.core.scenefile import dumps_scene, write_scenes
from deskorg.datasets.simulate import simulate_synthetic

MLN_DATA = os.path.join(os.path.dirname(__file__), "..", "mln", "data", "mln")
CSV = "id,name,force_n,displacement_mm,mass_kg,judgment,person\no1,,4.0,1.0,0.40,,\no2,,1.0,5.0,0.05,,\n"


def _scene_dict() -> dict:
    return json.loads(dumps_scene(simulate_synthetic(1, seed=5)[0]))


def _scene_with(**obj) -> str:
    raw = _scene_dict()
    raw["objects"][0].update(obj)
    return json.dumps(raw)


def _png_header(width: int, height: int) -> bytes:
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + \
        chunk(b"IEND", b"")


GENERIC = {  # name -> bytes (None: the file is missing; "dir"/"fifo": made as such)
    "missing": None,
    "directory": "dir",
    "fifo": "fifo",
    "nul bytes": b"\0\0\0\0",
    "latin-1": "caf\xe9 cr\xe8me\n".encode("latin-1"),
}
# per format, inputs of the right shape with one bad value, and the line the problem is on (None: a whole-file
# problem)
FORMAT = {
    "scenes": {
        "truncated line": (json.dumps(_scene_dict())[:40] + "\n", 1),
        "huge integer": (dumps_scene(simulate_synthetic(1, seed=5)[0]) + "\n" + _scene_with(x=10**400) + "\n", 2),
        "lone surrogate": (_scene_with(name="\\ud800").replace("\\\\ud800", "\\ud800") + "\n", 1),
        "wrong type": (_scene_with(utility="high") + "\n", 1),
    },
    "model": {
        "not a model": ("this is not a model file\n", None),
        "json": ('{"format": "deskorg-model"}\n', None),
    },
    "csv": {
        "bad number": ("id,name,force_n,displacement_mm,mass_kg,judgment,person\no1,,four,1.0,0.40,,\n", 2),
        "huge mass": ("id,name,force_n,displacement_mm,mass_kg,judgment,person\no1,,4.0,1.0," + "9" * 400 + ",,\n", 2),
    },
    "mln": {
        "syntax": ("texture = {Soft, Hard}\ntexture(obj, texture)\n1.0 texture(?o, Soft) ^^ \n", 3),
        "undeclared": ("color = {Red}\n1.0 colour(?o, Red)\n", 2),
    },
    "image": {
        "text": ("not an image\n", None),
        "png bomb": (_png_header(100_000, 100_000), None),  # the header claims 10^10 pixels
    },
    "coco": {
        "not json": ("[{\"category_id\": 1,\n", 2),
        "wrong type": ('[{"image_id": 1, "category_id": 1, "segmentation": 5, "score": "high"}]\n', None),
    },
    "categories": {
        "list id": ('{"1": ["x"]}\n', None),
        "not json": ("{\n", 2),
    },
    "db": {
        "syntax": ("shape(O1, Round)\nshape(O1 Round\n", 2),
        "undeclared": ("shape(O1, Round)\nsmell(O1, Bad)\n", 2),
    },
}


def _make(path, content) -> None:
    if content == "dir":
        path.mkdir()
    elif content == "fifo":
        os.mkfifo(path)
    elif content is not None:
        path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8", "surrogatepass"))


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    d = tmp_path_factory.mktemp("good")
    scenes = d / "good.jsonl"
    write_scenes(simulate_synthetic(3, seed=2), scenes)
    model = d / "good.model"
    r = CliRunner().invoke(main, ["train", str(scenes), "--model", "random", "-o", str(model)])
    assert r.exit_code == 0, r.output
    mln_model = d / "mln.model"
    r = CliRunner().invoke(main, ["train", str(scenes), "--model", "mln", "--modalities", "V", "-o", str(mln_model)])
    assert r.exit_code == 0, r.output
    (d / "good.csv").write_text(CSV)
    places = d / "places.jsonl"  # training scenes for `place`: objects in named places
    places.write_text(json.dumps({"scene": "t", "places": [{"name": "drawer", "kind": "off-desk"}],
                                  "objects": [{"id": "o1", "name": "pen", "place": "drawer"}]}) + "\n")
    try:  # the perception readers need the vision extra
        import cv2

        from deskorg.perceive.synth import synth_photo

        photo = d / "photo.png"
        cv2.imwrite(str(photo), synth_photo(3, seed=1, width=400, height=300).image)
        (d / "dets.json").write_text("[]\n")
        (d / "cats.json").write_text('{"1": "cup"}\n')
        vision = {"photo": photo, "dets": d / "dets.json", "cats": d / "cats.json"}
    except ImportError:
        vision = {}
    one = d / "one.jsonl"  # `plan` takes one scene per file
    write_scenes(simulate_synthetic(1, seed=2), one)
    return {**vision, "scenes": scenes, "one": one, "places": places, "model": model, "mln_model": mln_model, "csv": d / "good.csv",
            "mln": os.path.join(MLN_DATA, "objects.mln"), "db": os.path.join(MLN_DATA, "objects.db")}


# reader -> (format, argv with {bad}, {good...} and {out} placeholders)
READERS = {
    "annotate": ("scenes", ["annotate", "{bad}", "-o", "{out}/a.jsonl"]),
    "train": ("scenes", ["train", "{bad}", "--model", "random", "-o", "{out}/m.model"]),
    "organize scenes": ("scenes", ["organize", "{bad}", "--model-file", "{model}", "-o", "{out}/o.jsonl"]),
    "organize --places-from": ("scenes", ["organize", "{scenes}", "--model-file", "{model}", "--places-from",
                                          "{bad}", "-o", "{out}/o.jsonl"]),
    "render": ("scenes", ["render", "{bad}", "-o", "{out}/png"]),
    "evaluate": ("scenes", ["evaluate", "{bad}", "--quick", "-o", "{out}/ev"]),
    "place train": ("scenes", ["place", "{bad}", "{scenes}", "-o", "{out}/p.jsonl"]),
    "place objects": ("scenes", ["place", "{places}", "{bad}", "-o", "{out}/p.jsonl"]),
    "plan --current": ("scenes", ["plan", "--current", "{bad}", "--goal", "{one}", "-o", "{out}/plan.json"]),
    "plan --goal": ("scenes", ["plan", "--current", "{one}", "--goal", "{bad}", "-o", "{out}/plan.json"]),
    "haptics --scene-file": ("scenes", ["haptics", "{csv}", "--scene-file", "{bad}", "-o", "{out}/h.jsonl"]),
    "mln export --scenes": ("scenes", ["mln", "export", "--scenes", "{bad}", "--db-out", "{out}/x.db"]),
    "organize --model-file": ("model", ["organize", "{scenes}", "--model-file", "{bad}", "-o", "{out}/o.jsonl"]),
    "explain": ("model", ["explain", "{bad}"]),
    "mln export --model-file": ("model", ["mln", "export", "--model-file", "{bad}", "--mln-out", "{out}/x.mln"]),
    "haptics": ("csv", ["haptics", "{bad}", "-o", "{out}/h.jsonl"]),
    "mln learn MLN": ("mln", ["mln", "learn", "{bad}", "{db}", "--query", "is_a", "-o", "{out}/l.mln"]),
    "mln query MLN": ("mln", ["mln", "query", "{bad}", "{db}", "--query", "is_a", "-o", "{out}/q.txt"]),
    "mln import": ("mln", ["mln", "import", "{bad}", "-o", "{out}/i.model"]),
    "mln desk --formulas": ("mln", ["mln", "desk", "--formulas", "{bad}"]),
    "perceive PHOTO": ("image", ["perceive", "{bad}", "--desk-size", "1.6x0.9", "-o", "{out}/s.jsonl"]),
    "perceive --detections": ("coco", ["perceive", "{photo}", "--desk-size", "1.6x0.9", "--detections", "{bad}",
                                       "-o", "{out}/s.jsonl"]),
    "perceive --categories": ("categories", ["perceive", "{photo}", "--desk-size", "1.6x0.9", "--detections",
                                             "{dets}", "--categories", "{bad}", "-o", "{out}/s.jsonl"]),
    "mln learn DB": ("db", ["mln", "learn", "{mln}", "{bad}", "--query", "is_a", "-o", "{out}/l.mln"]),
    "mln query DB": ("db", ["mln", "query", "{mln}", "{bad}", "--query", "is_a", "-o", "{out}/q.txt"]),
}
# the format-specific inputs a reader is not fed: `mln desk --formulas` reads formula lines over the desk's
# predicates (its 'undeclared' case is a different file), `mln import` a learned desk MLN
SKIP = {("mln desk --formulas", "undeclared"), ("mln import", "undeclared")}


def _invoke(args, seconds: float = 60.0):
    """CliRunner's result, failing the test if the reader has not returned within ``seconds`` (a reader that
    opened a FIFO nobody writes to would block forever)."""
    out: list = []
    t = threading.Thread(target=lambda: out.append(CliRunner().invoke(main, args)), daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"{' '.join(args)}: still running after {seconds} s"
    return out[0]


def _cases():
    for reader, (fmt, _) in READERS.items():
        for name in GENERIC:
            yield pytest.param(reader, name, id=f"{reader}-{name}")
        for name in FORMAT[fmt]:
            if (reader, name) not in SKIP:
                yield pytest.param(reader, name, id=f"{reader}-{name}")


@pytest.mark.parametrize("reader, case", list(_cases()))
def test_every_reader_names_the_file_it_refuses(reader, case, good, tmp_path):
    fmt, argv = READERS[reader]
    if case == "fifo" and not hasattr(os, "mkfifo"):
        pytest.skip("needs FIFOs")
    if reader.startswith("perceive") and "photo" not in good:
        pytest.skip("needs the vision extra (OpenCV)")
    ext = {"scenes": ".jsonl", "model": ".model", "csv": ".csv", "mln": ".mln", "db": ".db", "image": ".png",
           "coco": ".json", "categories": ".json"}[fmt]
    bad = tmp_path / f"hostile input{ext}"  # a space too: the name must come through whole
    content, line = (GENERIC[case], None) if case in GENERIC else FORMAT[fmt][case]
    _make(bad, content)
    out = tmp_path / "out"
    out.mkdir()
    args = [a.format(bad=bad, out=out, **{k: str(v) for k, v in good.items()}) for a in argv]
    r = _invoke(args)
    msg = r.output
    assert r.exit_code == 2, f"{reader} on {case}: exit {r.exit_code}\n{msg}"
    assert "Traceback" not in msg, msg
    assert str(bad) in msg, f"{reader} on {case}: the message does not name {bad}:\n{msg}"
    if case in ("missing", "directory", "fifo"):  # a problem with the whole file has no line
        assert f"{bad}:1" not in msg, f"{reader} on {case}: a line for a whole-file problem:\n{msg}"
    if line is not None:
        assert f"{bad}:{line}" in msg, f"{reader} on {case}: the message does not name line {line}:\n{msg}"
    words = ("expected", "not ", "no ", "unknown", "undeclared", "missing", "cannot", "must", "invalid")
    assert any(w in msg.lower() for w in words), f"{reader} on {case}: the message says nothing of what was " \
                                                 f"expected:\n{msg}"
    doubled = re.search(r"\b(\w+) \1\b", msg.replace(str(bad), "FILE"))  # json's "starting at" + " at column"
    assert doubled is None, f"{reader} on {case}: {doubled.group(0)!r} in:\n{msg}"
    # nothing written by a refused run
    assert sorted(p.name for p in out.iterdir()) == [], f"{reader} on {case} wrote {list(out.iterdir())}"
