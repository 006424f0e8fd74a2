"""Issue 24, the readers' second pass: inputs no reader should choke on, and strings every writer
must write so that its own readers take them back."""

from __future__ import annotations

import json
import os
import threading
import warnings
from dataclasses import replace

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deskorg.cli import main
from deskorg.core.domain import DeskObject, Scene
from deskorg.core.reading import InputWarning, load_json, read_text, split_lines
from deskorg.core.scenefile import OBJECT_KEYS, SCENE_KEYS, SceneFileError, parse_scenes, read_scenes, write_scenes
from deskorg.datasets.simulate import simulate_synthetic
from deskorg.errors import DeskorgError


def _in_time(fn, seconds: float = 10.0):
    """``fn()``'s exception (or result), failing the test if it has not returned within ``seconds``
    (a reader blocked on a FIFO would otherwise hang the whole run)."""
    out: list = []

    def run():
        try:
            out.append(fn())
        except BaseException as e:  # noqa: BLE001 - handed back to the test
            out.append(e)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"still reading after {seconds} s"
    return out[0]


def _scene_line(**obj) -> str:
    o = {"id": "a", "x": 0.0, "y": 0.0, "w": 0.1, "d": 0.1, **obj}
    return json.dumps({"scene": "s1", "objects": [o]})


# ------------------------------------------------------------------------------ non-regular files
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_nobody_writes_to_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "scenes.jsonl"
    os.mkfifo(fifo)
    err = _in_time(lambda: read_scenes(fifo))
    assert isinstance(err, SceneFileError) and str(err) == f"{fifo}: is a pipe (FIFO), not a regular file; " \
                                                           "expected a .jsonl scene file"


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
@pytest.mark.parametrize("reader", ["scenes", "model", "categories", "formulas", "image"])
def test_dev_zero_is_refused_before_any_read_by_every_reader(reader):
    # a device's st_size is 0: the old size check let the model, --categories and --formulas readers
    # read 7.7 GB of zeros, and the others 2 GiB
    if reader in ("categories", "image"):
        pytest.importorskip("cv2")  # here, not in read(): _in_time runs it in a thread and returns what it raised

    def read():
        if reader == "scenes":
            return read_scenes("/dev/zero")
        if reader == "model":
            from deskorg.models.persistence import load_model
            return load_model("/dev/zero")
        if reader == "categories":
            from deskorg.perceive.coco import read_categories
            return read_categories("/dev/zero")
        if reader == "formulas":
            return CliRunner().invoke(main, ["mln", "desk", "--formulas", "/dev/zero"])
        from deskorg.perceive import load_image
        return load_image("/dev/zero")

    got = _in_time(read)
    msg = got.output if hasattr(got, "output") else str(got)
    assert isinstance(got, DeskorgError) or got.exit_code == 2
    assert "/dev/zero" in msg and "is a device, not a regular file" in msg


def test_stdin_of_zeros_stops_at_the_first_nul(monkeypatch):
    import io
    import sys

    class Endless(io.RawIOBase):
        read_bytes = 0

        def readable(self):
            return True

        def readinto(self, b):
            Endless.read_bytes += len(b)
            b[:] = bytes(len(b))
            return len(b)

    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BufferedReader(Endless())))
    with pytest.raises(SceneFileError, match=r"<stdin>:1: holds a NUL byte at byte 0"):
        read_scenes("-")
    assert Endless.read_bytes <= 4 << 20


def test_a_text_only_stdin_gets_the_same_checks(monkeypatch):
    # a stdin without .buffer (StringIO, as click's test runner and embedding programs give) was read
    # whole with no bound and no NUL check
    import io
    import sys

    monkeypatch.setattr(sys, "stdin", io.StringIO('{"scene": "s1"}\n\0\0'))
    with pytest.raises(SceneFileError, match=r"<stdin>:2: holds a NUL byte at byte 16: a binary file"):
        read_scenes("-")

    class Counting(io.StringIO):
        taken = 0

        def read(self, n=-1):
            out = super().read(n)
            Counting.taken += len(out)
            return out

    monkeypatch.setattr(sys, "stdin", Counting("x" * (5 << 20)))
    with pytest.raises(SceneFileError, match=r"<stdin>: larger than 1,000 bytes, expected a scene file"):
        read_text("-", "a scene file", max_bytes=1000)
    assert Counting.taken <= 1001


def test_reading_stops_at_the_bound_not_after_the_whole_file(tmp_path):
    p = tmp_path / "big.jsonl"
    p.write_text("x" * 5000)
    with pytest.raises(SceneFileError, match="larger than 1,000 bytes"):
        read_text(p, "a scene file", max_bytes=1000)


@pytest.mark.parametrize("what", ["categories", "formulas"])
def test_latin1_categories_and_formulas_name_the_file_and_the_encoding(tmp_path, what):
    if what == "categories":
        pytest.importorskip("cv2")
        from deskorg.perceive.coco import read_categories

        p = tmp_path / "cats.json"
        p.write_bytes('{"1": "caf\xe9"}'.encode("latin-1"))
        with pytest.raises(DeskorgError) as e:
            read_categories(p)
        msg = str(e.value)
    else:
        p = tmp_path / "extra.mln"
        p.write_bytes("// caf\xe9\n".encode("latin-1"))
        r = CliRunner().invoke(main, ["mln", "desk", "--formulas", str(p)])
        assert r.exit_code == 2
        msg = r.output
    assert f"{p}:1" in msg and "not UTF-8" in msg and "Latin-1" in msg


# ------------------------------------------------------------------------------ JSON values
@pytest.mark.parametrize("digits", [400, 5001])
@pytest.mark.parametrize("field", ["x", "utility"])
def test_an_integer_too_large_for_a_float_is_a_located_error(field, digits):
    line = _scene_line(**{field: "HUGE"}).replace('"HUGE"', "1" + "0" * (digits - 1))
    with pytest.raises(SceneFileError) as e:
        parse_scenes([line], "big.jsonl")
    assert str(e.value) == (f"big.jsonl:1 scene s1: objects[0].{field} is a {digits:,}-digit integer, expected a "
                            "number of at most 300 digits (one that fits a float)")


def test_desk_width_of_ten_to_the_400_is_located():
    raw = json.loads(_scene_line())
    raw["desk"] = {"width": "HUGE", "depth": 1}
    with pytest.raises(SceneFileError, match=r"f:1 scene s1: desk.width is a 401-digit integer"):
        parse_scenes([json.dumps(raw).replace('"HUGE"', "1" + "0" * 400)], "f")


def test_a_lone_surrogate_is_refused_with_its_place():
    with pytest.raises(SceneFileError) as e:
        parse_scenes([_scene_line(name="N").replace('"N"', '"cup \\ud800"')], "s.jsonl")
    assert str(e.value).startswith("s.jsonl:1 scene s1: objects[0].name holds a lone surrogate")
    # a surrogate pair is a valid character and is kept
    (s,) = parse_scenes([_scene_line(name="N").replace('"N"', '"cup \\ud83d\\ude00"')], "s.jsonl")
    assert s.objects[0].name == "cup \U0001F600"


def test_load_json_of_other_readers_locates_huge_numbers_too():
    with pytest.raises(SceneFileError, match=r"plan.json:3: steps\[0\].x is a 999-digit integer"):
        load_json('{"steps": [{"x": ' + "9" * 999 + "}]}", "plan.json", line=3)


# ------------------------------------------------------------------------------ line breaks
@pytest.mark.parametrize("sep", ["\u2028", "\u2029", "\x85", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e"])
def test_lines_split_only_at_newlines(tmp_path, sep):
    # a raw U+2028 inside a JSON string is valid JSON; str.splitlines cut such lines in two
    p = tmp_path / "u.jsonl"
    line = _scene_line(name=f"mug{sep}blue")
    if sep < " ":
        line = line.replace(json.dumps(sep)[1:-1], sep)  # raw, as another tool might write it
    p.write_text(line + "\r\n", encoding="utf-8")
    if sep < " ":  # a raw control character is not valid JSON: refused, on its line
        with pytest.raises(SceneFileError, match=f"{p}:1: not valid JSON"):
            read_scenes(p)
        return
    (s,) = read_scenes(p)
    assert s.objects[0].name == f"mug{sep}blue"
    assert split_lines("a\u2028b\r\nc\n") == ["a\u2028b", "c"]


def test_annotate_round_trips_a_name_with_a_line_separator(tmp_path):
    scene = simulate_synthetic(1, seed=2)[0]
    objs = [replace(o, name=f"note{ch}pad") for o, ch in zip(scene.objects, "\u2028\x85\u2029" * 9)]
    src, out = tmp_path / "in.jsonl", tmp_path / "u.jsonl"
    write_scenes([scene.with_objects(objs, None)], src)
    assert "\u2028" not in src.read_text(encoding="utf-8")  # written as \\u2028: one line everywhere
    r = CliRunner().invoke(main, ["annotate", str(src), "-o", str(out)])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["annotate", str(out), "-o", str(tmp_path / "again.jsonl")])
    assert r.exit_code == 0, r.output
    assert [o.name for o in read_scenes(tmp_path / "again.jsonl")[0].objects] == [o.name for o in objs]


@pytest.mark.parametrize("ch", ["\u2028", "\x85", "\x0c"])
def test_a_scene_id_or_person_with_a_rare_line_break_is_refused_naming_it(tmp_path, ch):
    # str.splitlines and Unicode-aware editors break the id there; JSON, CSV and terminals do not
    for key in ("scene", "person"):
        raw = json.loads(_scene_line())
        raw[key] = f"desk{ch}one"
        p = tmp_path / "s.jsonl"
        p.write_text(json.dumps(raw) + "\n", encoding="utf-8")
        with pytest.raises(SceneFileError, match=rf"{p}:1.*{key} .* contains the control character U\+{ord(ch):04X}"):
            read_scenes(p)


# any Unicode but lone surrogates (which no UTF-8 file can hold); ids without whitespace, and ids, scene ids
# and people without control characters (a NUL, a right-to-left override, a line separator), as the format says
_TEXT = st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=12)
_NAME = st.text(st.characters(blacklist_categories=("Cs", "Cc", "Cf", "Zl", "Zp")), min_size=1, max_size=12)
_ID = _NAME.filter(lambda s: not any(c.isspace() for c in s))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(sid=_NAME, person=st.none() | _NAME, ids=st.lists(_ID, min_size=1, max_size=4, unique=True),
       names=st.lists(st.none() | _TEXT, min_size=4, max_size=4), extra=st.dictionaries(_TEXT, _TEXT, max_size=2))
def test_every_string_written_reads_back(tmp_path, sid, person, ids, names, extra):
    objs = tuple(DeskObject(id=i, name=n, color="red", x=0.0, y=0.0, w=0.1, d=0.1,
                            extra={k: v for k, v in extra.items() if k not in OBJECT_KEYS})
                 for i, n in zip(ids, names))
    scene = Scene(scene=sid, objects=objs, person=person,
                  extra={k: v for k, v in extra.items() if k not in SCENE_KEYS})
    p = tmp_path / "rt.jsonl"
    write_scenes([scene, replace(scene, scene=sid + "#2")], p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        back = read_scenes(p)
    assert back == [scene, replace(scene, scene=sid + "#2")]
    assert [o.extra for o in back[0].objects] == [o.extra for o in objs]
    assert back[0].extra == scene.extra
    assert len(p.read_bytes().split(b"\n")) == 3


# ------------------------------------------------------------------------------ haptics
def test_haptics_refuses_an_id_its_readers_would_reject():
    from deskorg.perceive.haptics import parse_measurements

    with pytest.raises(SceneFileError, match=r"m.csv:2 object 'my cup': id 'my cup' contains whitespace"):
        parse_measurements("id,force_n,displacement_mm\nmy cup,2,1\n", "m.csv")


@pytest.mark.parametrize("row, problem", [
    ("a,1e308,1e-300", "force_n '1e308' is too large, expected at most 1e+15"),
    ("a,1e14,1e-290", "is a stiffness of 1e+304 N/mm, expected at most 1e+15"),
])
def test_haptics_extreme_measurements_are_located_refusals(row, problem):
    from deskorg.perceive.haptics import haptics_scene, parse_measurements

    with pytest.raises(SceneFileError) as e:
        haptics_scene(parse_measurements(f"id,force_n,displacement_mm\n{row}\nb,1,1\n", "m.csv"))
    assert str(e.value).startswith("m.csv:2 object a: ") and problem in str(e.value)


def test_haptics_values_far_apart_give_a_confidence_not_a_math_error():
    from deskorg.perceive.haptics import annotate_haptics, parse_measurements

    rows = parse_measurements("id,stiffness_n_per_mm\na,1e-300\nb,1e15\n", "m.csv")
    ann = annotate_haptics(rows)
    assert {h.confidence["rigidity"] for h in ann.values()} == {1.0}


@pytest.mark.parametrize("flag", ["--rigidity-threshold", "--mass-threshold"])
@pytest.mark.parametrize("threshold", ["inf", "nan", "0"])
def test_rigidity_threshold_inf_is_refused_naming_the_option(tmp_path, threshold, flag):
    p = tmp_path / "m.csv"
    p.write_text("id,force_n,displacement_mm\na,2,1\n")
    r = CliRunner().invoke(main, ["haptics", str(p), flag, threshold])
    assert r.exit_code == 2 and f"{flag} {float(threshold)!r}: expected a positive, finite " in r.output, r.output
    assert "Traceback" not in r.output


# ------------------------------------------------------------------------------ categories, images
def test_categories_with_list_or_dict_ids_are_located_errors(tmp_path):
    pytest.importorskip("cv2")
    from deskorg.perceive.coco import read_categories

    for bad in ([1, 2], {"a": 1}, True):
        p = tmp_path / "cats.json"
        p.write_text(json.dumps({"categories": [{"id": 1, "name": "cup"}, {"id": bad, "name": "book"}]}))
        with pytest.raises(DeskorgError, match=rf"^{p}: categories\[1\] has id .* expected an integer id"):
            read_categories(p)
    p.write_text(json.dumps({"1": "cup", "x": "book"}))
    with pytest.raises(DeskorgError, match=rf"^{p}: entry 'x'"):
        read_categories(p)
    p.write_text(json.dumps({"categories": [{"id": 44, "name": "bottle"}]}))
    assert read_categories(p) == {44: "bottle"}


def _png_header(width: int, height: int) -> bytes:
    import struct
    import zlib

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + \
        chunk(b"IEND", b"")


@pytest.mark.parametrize("size", [(100_000, 100_000), (20_000, 20_000)])
def test_a_png_bomb_is_refused_from_its_header_before_decoding(tmp_path, size):
    pytest.importorskip("cv2")
    from deskorg.perceive import ImageError, load_image

    p = tmp_path / "bomb.png"
    p.write_bytes(_png_header(*size))
    with pytest.raises(ImageError) as e:
        load_image(p)
    assert str(e.value).startswith(f"{p}: its header says {size[0]} x {size[1]} pixels, more than the 50,000,000")


def test_image_size_reads_png_and_jpeg_headers():
    cv2 = pytest.importorskip("cv2")
    import numpy as np

    from deskorg.perceive import image_size

    img = np.zeros((30, 50, 3), np.uint8)
    for ext in (".png", ".jpg"):
        assert image_size(cv2.imencode(ext, img)[1].tobytes()) == (50, 30)
    assert image_size(b"GIF89a") is None


# ------------------------------------------------------------------------------ doubtful photos
def test_a_grayscale_photo_warns_and_reports_no_colours():
    cv2 = pytest.importorskip("cv2")
    from deskorg.perceive import perceive
    from deskorg.perceive.synth import synth_photo

    p = synth_photo(5, seed=3)
    gray = cv2.cvtColor(cv2.cvtColor(p.image, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
    with pytest.warns(InputWarning, match=r"gray.png: the photo has no colour \(grayscale\)"):
        s = perceive(gray, p.scene.desk, p.corners, source="gray.png")
    assert all(o.color is None and "color" not in o.extra["confidence"] for o in s.objects)
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)  # the colour photo raises no doubt
        colour = perceive(p.image, p.scene.desk, p.corners, source="colour.png")
    assert all(o.color is not None for o in colour.objects)


def test_a_noise_photo_warns_that_its_object_is_implausible():
    pytest.importorskip("cv2")
    import numpy as np

    from deskorg.core.domain import Desk
    from deskorg.perceive import PerceptionError, perceive

    noise = np.random.default_rng(0).integers(0, 256, (400, 600, 3), dtype=np.uint8)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        try:
            perceive(noise, Desk(1.6, 0.9), "20,380;580,380;560,20;40,20", source="noise.png")
        except PerceptionError as e:  # finding nothing is a fine answer too
            assert "noise.png" in str(e)
            return
    assert any("of the desk: the photo may not show the desk" in str(w.message) for w in caught)


# ------------------------------------------------------------------------------ full disk
def test_a_full_disk_names_the_output_not_a_temporary_file(tmp_path, monkeypatch):
    import io

    from deskorg.core.files import atomic_dir, atomic_write_bytes, atomic_write_many, atomic_write_text

    class Full(io.RawIOBase):
        def writable(self):
            return True

        def write(self, b):
            raise OSError(28, "No space left on device")

    real_fdopen = os.fdopen
    monkeypatch.setattr(os, "fdopen", lambda fd, mode="r", *a, **kw: (os.close(fd), Full())[1] if "w" in mode
                        else real_fdopen(fd, mode, *a, **kw))
    out = tmp_path / "out.jsonl"
    for write in (lambda: atomic_write_text(out, "x"), lambda: atomic_write_many([(out, "x")])):
        with pytest.raises(OSError) as e:
            write()
        assert e.value.filename == str(out) and e.value.strerror == "No space left on device"
    with pytest.raises(OSError) as e:
        with atomic_dir(tmp_path / "pics") as tmp:
            atomic_write_bytes(tmp / "a.png", b"x")
    assert e.value.filename == str(tmp_path / "pics" / "a.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
