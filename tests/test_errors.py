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
    "SceneFileError": (ValueError, "deskorg.core.scenefile"),
    "PlanError": (ValueError, "deskorg.robot.planner"),
    "LayoutError": (ValueError, "deskorg.organize.layouts"),
    "PlacementError": (RuntimeError, "deskorg.core.packing"),
    "PlacementRejected": (ValueError, "deskorg.web.rules"),
    "DatabaseError": (RuntimeError, "deskorg.web.db"),
    "DatabaseBusy": (RuntimeError, "deskorg.web.db"),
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
    "InputError": (ValueError, "deskorg.errors"),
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
