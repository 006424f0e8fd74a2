"""One argument order across the API (data, then where it goes); near-miss scene keys; warnings beside errors."""

from __future__ import annotations

import json
import warnings

import pytest

import deskorg
from deskorg.core.scenefile import read_scenes, write_scenes
from deskorg.errors import SceneFileError


def test_write_scenes_takes_the_scenes_first_and_the_old_order_with_a_warning(tmp_path):
    scenes = deskorg.simulate_study(participants=1, scenes=2, objects=3, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert write_scenes(scenes, tmp_path / "a.jsonl") == 2
    with pytest.warns(DeprecationWarning, match=r"call write_scenes\(scenes, path\)"):
        assert write_scenes(tmp_path / "b.jsonl", scenes) == 2
    assert (tmp_path / "a.jsonl").read_text() == (tmp_path / "b.jsonl").read_text()
    with pytest.raises(TypeError, match=r"write_scenes\(scenes, path\): path is a list"):
        write_scenes(scenes, [tmp_path / "c.jsonl"])


def test_save_model_in_the_wrong_order_says_which_is_right(tmp_path):
    model = deskorg.make_model("random").fit(deskorg.simulate_study(participants=1, scenes=3, objects=3, seed=0))
    with pytest.raises(TypeError, match="the model comes first, then the path"):
        deskorg.save_model(str(tmp_path / "m.model"), model)
    assert not (tmp_path / "m.model").exists()


def _line(**scene):
    obj = {"id": "o1", "name": "cup", "color": "red", "shape": "cube", "size": "small", "weight": "light",
           "rigidity": "hard", "utility": 3, "x": 0.1, "y": 0.1, "w": 0.05, "d": 0.05}
    return json.dumps({"scene": "s1", "objects": [obj], **scene}) + "\n"


def test_a_misspelt_desk_is_an_error_not_a_default_desk(tmp_path):
    f = tmp_path / "s.jsonl"
    f.write_text(_line(dsk={"width": 2.0, "depth": 1.0}))
    with pytest.raises(SceneFileError, match="key 'dsk' is not a format key; did you mean 'desk'"):
        read_scenes(f)
    # beside a real desk it is only a warning
    f.write_text(_line(dsk={"width": 2.0, "depth": 1.0}, desk={"width": 1.6, "depth": 0.9}))
    with pytest.warns(UserWarning, match="did you mean 'desk'"):
        assert read_scenes(f)[0].desk.width == 1.6


def test_warnings_are_shown_when_the_file_also_has_errors(tmp_path):
    f = tmp_path / "s.jsonl"
    line = json.loads(_line())
    line["objects"][0].update(colr="red", color="purple")
    f.write_text(json.dumps(line) + "\n")
    with pytest.warns(UserWarning, match="key 'colr'.*did you mean 'color'"), pytest.raises(SceneFileError,
                                                                                           match="purple"):
        read_scenes(f)
