"""The house rules, read from the source with ``ast``: imports point one way and private names stay home.

Layers, bottom up: core (and errors) <- organize, simulate (the data generators, built on core; the noise
protocol needs them) <- models, mln <- experiments <- edges (render, haptics, perceive, robot, web, cli).  A module imports deskorg modules of its own layer or below, at module
level or inside a function alike; no module imports a leading-underscore name from another module; only the
CLI imports click and rich, only the web app FastAPI.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = SRC / "deskorg"

LAYER = {"_version": 0, "errors": 0, "core": 0, "organize": 1, "simulate": 1, "semantic": 1, "models": 2, "mln": 2, "experiments": 3, "render": 4, "haptics": 4, "perceive": 4, "robot": 4, "web": 4, "cli": 4}
ONLY_IN = {"click": "cli", "rich": "cli", "fastapi": "web", "starlette": "web"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, name: str):
    """(line, imported module, names or None) for every import in ``path`` (module ``name``), relative ones resolved."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name, None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield node.lineno, mod, [a.name for a in node.names]


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "deskorg" or len(parts) < 2:
        return None
    return LAYER.get(parts[1])


SOURCES = sorted(p for p in PKG.rglob("*.py") if p.name != "__main__.py")


def test_every_package_has_a_layer():
    tops = {p.relative_to(PKG).parts[0].removesuffix(".py") for p in SOURCES} - {"__init__"}
    assert tops <= set(LAYER), tops - set(LAYER)


def _problems(path: Path, me: str) -> list[str]:
    mine = _layer(me)
    problems = []
    for line, mod, names in _imports(path, me):
        where = f"{me}:{line}"
        top = mod.split(".")[0]
        if top in ONLY_IN and (len(me.split(".")) < 2 or me.split(".")[1] != ONLY_IN[top]):
            problems.append(f"{where}: imports {top}, which only deskorg.{ONLY_IN[top]} may")
        if mine is None:  # deskorg/__init__: the public API may reach every layer (lazily)
            continue
        theirs = _layer(mod)
        if theirs is not None and theirs > mine:
            problems.append(f"{where}: {me} (layer {mine}) imports {mod} (layer {theirs})")
        if names and top == "deskorg":
            for n in names:
                # importing a submodule by name (`from . import _common`) is fine; a private *name* is not
                if n.startswith("_") and not n.startswith("__") and mod != me and \
                        not (PKG.parent / (mod.replace(".", "/") + f"/{n}.py")).exists():
                    problems.append(f"{where}: imports the private name {n} from {mod}")
    return problems


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(SRC)))
def test_imports_point_down_and_private_names_stay_home(path):
    problems = _problems(path, _module_name(path))
    assert not problems, "\n".join(problems)


def test_the_rules_catch_what_they_should(tmp_path):
    # the checker itself can fail: an upward import, a private name and click outside the CLI are all found
    probe = tmp_path / "probe.py"
    probe.write_text("import click\nfrom ..models.forest import TreeEnsemble\n"
                     "def f():\n    from .scenefile import _fmt\n    from . import scenefile\n")
    found = "\n".join(_problems(probe, "deskorg.core.probe"))
    assert "(layer 0) imports deskorg.models.forest (layer 2)" in found
    assert "private name _fmt from deskorg.core.scenefile" in found
    assert "imports click, which only deskorg.cli may" in found
    assert found.count("\n") == 2
