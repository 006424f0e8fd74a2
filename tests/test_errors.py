"""One error family: every error deskorg defines lives in deskorg.errors, derives from DeskorgError and keeps its
builtin base; the modules that raise them re-export the same classes."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import click
import pytest

from deskorg import errors
from deskorg.errors import DeskorgError

PKG = Path(errors.__file__).resolve().parent

# class -> (its builtin base, the module it was defined in before and is still importable from)
KNOWN = {
    "InputError": (ValueError, "deskorg.errors"),
    "SceneFileError": (ValueError, "deskorg.core.scenefile"),
    "PlanError": (ValueError, "deskorg.robot.planner"),
    "LayoutError": (ValueError, "deskorg.organize.layouts"),
    "PlacementError": (RuntimeError, "deskorg.core.packing"),
    "PlacementRejected": (ValueError, "deskorg.web.rules"),
    "DatabaseError": (RuntimeError, "deskorg.web.db"),
    "DatabaseBusy": (RuntimeError, "deskorg.web.db"),
    "DatabaseFull": (RuntimeError, "deskorg.web.db"),
    "Locked": (Exception, "deskorg.web.db"),
    "WeakTokenError": (ValueError, "deskorg.web.auth"),
    "MLNParseError": (ValueError, "deskorg.mln.parse"),
    "PerceptionError": (ValueError, "deskorg.perceive.homography"),
    "CornerError": (ValueError, "deskorg.perceive.homography"),
    "DetectionError": (ValueError, "deskorg.perceive.coco"),
    "ImageError": (ValueError, "deskorg.perceive"),
    "InvalidParameterError": (ValueError, "deskorg.models.base"),
    "UnsupportedConditionError": (ValueError, "deskorg.errors"),
    "MissingExtraError": (ImportError, "deskorg.errors"),
    "SafetensorsError": (ValueError, "deskorg.semantic.safetensors"),
}


def test_every_error_is_a_deskorg_error_with_its_old_base_and_home():
    assert set(errors.__all__) == set(KNOWN) | {"DeskorgError"}
    for name, (base, home) in KNOWN.items():
        cls = getattr(errors, name)
        assert issubclass(cls, DeskorgError) and issubclass(cls, base), name
        if home.startswith(("deskorg.perceive", "deskorg.web")):
            pytest.importorskip("cv2" if "perceive" in home else "fastapi")
        assert getattr(importlib.import_module(home), name) is cls, (name, home)


def test_no_module_defines_its_own_error_class():
    found = []
    for path in PKG.rglob("*.py"):
        if path.name == "errors.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_") and \
                    (node.name.endswith(("Error", "Rejected", "Exception"))):
                found.append(f"{path.relative_to(PKG)}: {node.name}")
    assert not found, found


def test_the_cli_reports_any_deskorg_error_with_its_problems():
    from click.testing import CliRunner

    from deskorg.cli._common import friendly_errors

    class Odd(DeskorgError):  # no builtin base: caught because it is a DeskorgError
        problems = ["first problem", "second problem"]

    @click.command()
    @friendly_errors
    def cmd():
        raise Odd("x")

    r = CliRunner().invoke(cmd, [])
    assert r.exit_code == 2 and "error: first problem\nerror: second problem" in r.output


def test_input_errors_share_one_base_and_a_missing_extra_names_what_to_install():
    for name in ("SceneFileError", "LayoutError", "InvalidParameterError", "UnsupportedConditionError",
                 "MLNParseError", "PerceptionError", "PlacementRejected", "WeakTokenError"):
        assert issubclass(getattr(errors, name), errors.InputError), name
    e = errors.MissingExtraError("deskorg perceive", "vision", "cv2")
    assert e.extra == "vision" and e.name == "cv2" and isinstance(e, ImportError)
    assert str(e) == "deskorg perceive needs the vision extra (cv2 is not installed): pip install 'deskorg[vision]'"


def test_an_unknown_model_parameter_is_an_invalid_parameter_error():
    import deskorg

    with pytest.raises(errors.InvalidParameterError, match="no parameter n_trees"):
        deskorg.make_model("random", n_trees=3)
    with pytest.raises(errors.InvalidParameterError, match="no parameter 'n_trees'"):
        deskorg.make_model("random").set_params(n_trees=3)


def test_a_bug_reaches_the_cli_user_as_a_traceback_not_exit_2(tmp_path, monkeypatch):
    """A KeyError inside a model's organize is a bug: the CLI must not dress it up as a user error (exit 2)."""
    import subprocess
    import sys

    from click.testing import CliRunner

    import deskorg
    from deskorg.cli import main
    from deskorg.models.random import RandomOrganizer

    scenes = deskorg.simulate_study(participants=1, scenes=3, objects=3, seed=0)
    data, model = tmp_path / "s.jsonl", tmp_path / "m.zip"
    deskorg.write_scenes(scenes, data)
    deskorg.save_model(deskorg.make_model("random").fit(scenes), model)

    def broken(self, *a, **k):
        raise KeyError("bug inside predict")

    monkeypatch.setattr(RandomOrganizer, "organize", broken)
    r = CliRunner().invoke(main, ["organize", "--model", str(model), str(data), "-o", str(tmp_path / "o.jsonl")])
    assert r.exit_code == 1 and isinstance(r.exception, KeyError), (r.exit_code, r.output)
    # and in a real process, the user sees the traceback on stderr
    code = ("import sys; from deskorg.models.random import RandomOrganizer as R\n"
            "def broken(self, *a, **k): raise KeyError('bug inside predict')\n"
            "R.organize = broken\n"
            "from deskorg.cli import main; sys.argv = ['deskorg'] + sys.argv[1:]; main()")
    p = subprocess.run([sys.executable, "-c", code, "organize", "--model", str(model), str(data), "-o",
                        str(tmp_path / "o.jsonl")], capture_output=True, text=True)
    assert p.returncode == 1 and "Traceback (most recent call last)" in p.stderr, p.stderr
    assert "KeyError: 'bug inside predict'" in p.stderr


def test_the_cli_still_maps_an_input_error_to_exit_2(tmp_path):
    from click.testing import CliRunner

    import deskorg
    from deskorg.cli import main

    data = tmp_path / "s.jsonl"
    deskorg.write_scenes(deskorg.simulate_study(participants=1, scenes=2, objects=3, seed=0), data)
    r = CliRunner().invoke(main, ["train", "--model", "random", "--person", "nobody", str(data),
                                  "-o", str(tmp_path / "m.zip")])
    assert r.exit_code == 2 and "--person 'nobody': no scenes of that person" in r.output, r.output
    assert isinstance(r.exception, SystemExit)
