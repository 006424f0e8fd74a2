"""Issue 16: COCO ids of the wrong type, a desk size in centimetres, and no vision extra."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

cv2 = pytest.importorskip("cv2")

from deskorg.core.domain import Desk  # noqa: E402
from deskorg.perceive import desk_view, load_detections  # noqa: E402
from deskorg.perceive.coco import DetectionError  # noqa: E402
from deskorg.perceive.homography import PerceptionError  # noqa: E402

SEG = [[10, 10, 40, 10, 40, 40, 10, 40]]


def test_image_id_given_as_a_list_is_located(tmp_path):
    f = tmp_path / "d.json"
    f.write_text(json.dumps([{"image_id": [1, 2], "segmentation": SEG, "score": 0.9}]))
    with pytest.raises(DetectionError, match=r"d.json: detection 0: image_id \[1, 2\] is not an integer"):
        load_detections(f, (100, 100))


def test_category_id_given_as_a_list_is_located(tmp_path):
    f = tmp_path / "d.json"
    f.write_text(json.dumps({"annotations": [{"image_id": 1, "segmentation": SEG, "category_id": 1}],
                             "categories": [{"id": [1], "name": "cup"}]}))
    with pytest.raises(DetectionError, match=r"category 'cup' has id \[1\], expected an integer id"):
        load_detections(f, (100, 100))


def test_detections_file_with_bom_is_read(tmp_path):
    f = tmp_path / "d.json"
    f.write_bytes(b"\xef\xbb\xbf" + json.dumps([{"image_id": 1, "segmentation": SEG, "score": 0.9}]).encode())
    [d] = load_detections(f, (100, 100))
    assert d.mask.sum() > 0


def test_desk_size_in_centimetres_is_refused_before_allocating():
    corners = [(10, 90), (90, 90), (90, 10), (10, 10)]
    with pytest.raises(PerceptionError, match="is the desk size in metres"):
        desk_view(corners, Desk(160, 90), image_shape=(100, 100))
    assert desk_view(corners, Desk(1.6, 0.9), image_shape=(100, 100)).size == (800, 450)


def test_perceive_without_the_vision_extra_names_it(tmp_path):
    code = ("import sys; sys.modules['cv2'] = None\n"
            "from click.testing import CliRunner\nfrom deskorg.cli import main\n"
            f"r = CliRunner().invoke(main, ['perceive', {str(tmp_path / 'p.png')!r}, '--desk-size', '1.6x0.9'])\n"
            "print(r.exit_code); print(r.output)")
    (tmp_path / "p.png").write_bytes(b"")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout
    assert out.startswith("2\n") and "pip install 'deskorg[vision]'" in out and "Traceback" not in out


@pytest.mark.parametrize("key", ["\u00b2", "\u0663"])
def test_a_category_key_of_other_digits_is_refused_naming_it(tmp_path, key):
    # '\u00b2'.isdigit() is true and int() raised a bare ValueError; int('\u0663') read it as category 3
    from deskorg.perceive.coco import read_categories

    f = tmp_path / "cats.json"
    f.write_text(json.dumps({key: "bottle", "3": "cup"}), encoding="utf-8")
    with pytest.raises(DetectionError, match=rf"cats.json: entry '{key}'.*expected an integer id"):
        read_categories(f)
    assert read_categories(_write(tmp_path / "ok.json", {" 3 ": "cup", "-1": "x"})) == {3: "cup", -1: "x"}


def _write(path, obj):
    path.write_text(json.dumps(obj), encoding="utf-8")
    return path
