"""The house rules, read from the source with ``ast``: imports point one way and private names stay home.

Layers, bottom up: core (and errors, _version, _deprecated) <- organize, simulate and datasets (the data
generators and loaders, built on core; the noise protocol needs them), semantic <- mln (the Markov logic
engine, which depends on core alone) <- models (the organizers, the MLN's among them) <- experiments <- edges
(render, haptics, perceive, robot, web, cli).  A module imports deskorg modules of its own layer or below, at
module level or inside a function alike; no two modules import each other, directly or round a longer
loop; no module imports a leading-underscore name from another module; only the CLI imports
click and rich, only the web app FastAPI.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PKG = SRC / "deskorg"

LAYER = {"_version": 0, "_deprecated": 0, "errors": 0, "core": 0,
         "organize": 1, "simulate": 1, "datasets": 1, "semantic": 1,
         "mln": 2, "models": 3, "experiments": 4,
         "render": 5, "plotting": 5, "haptics": 5, "perceive": 5, "robot": 5, "web": 5, "cli": 5}
#: packages that may import only these deskorg packages (besides themselves)
ONLY_FROM = {"mln": {"core", "errors", "_deprecated"}}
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
            yield node.lineno, _from_module(node, package), [a.name for a in node.names]


def _from_module(node: ast.ImportFrom, package: str) -> str:
    """The module a ``from ... import`` in ``package`` names, a relative one resolved."""
    if not node.level:
        return node.module or ""
    base = package.split(".")
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "deskorg" or len(parts) < 2:
        return None
    return LAYER.get(parts[1])


SOURCES = sorted(p for p in PKG.rglob("*.py") if p.name != "__main__.py")


def test_every_package_has_a_layer():
    tops = {p.relative_to(PKG).parts[0].removesuffix(".py") for p in SOURCES} - {"__init__"}
    assert tops <= set(LAYER), tops - set(LAYER)


def _exists(module: str) -> bool:
    base = SRC / module.replace(".", "/")
    return base.with_suffix(".py").exists() or (base / "__init__.py").exists()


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
        if top == "deskorg" and not _exists(mod):  # e.g. a relative import left behind by a move
            problems.append(f"{where}: imports {mod}, which does not exist")
        mine_pkg, their_pkg = me.split(".")[1], mod.split(".")[1] if theirs is not None else None
        if mine_pkg in ONLY_FROM and their_pkg not in (None, mine_pkg, *ONLY_FROM[mine_pkg]):
            problems.append(f"{where}: {me} imports {mod}; deskorg.{mine_pkg} may import only "
                            f"{', '.join(sorted(ONLY_FROM[mine_pkg]))}")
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
    assert "(layer 0) imports deskorg.models.forest (layer 3)" in found
    assert "private name _fmt from deskorg.core.scenefile" in found
    assert "imports click, which only deskorg.cli may" in found
    assert found.count("\n") == 2
    # the engine imports core alone: the desk organiser, which needs the models' base, lives in models/
    engine = tmp_path / "engine.py"
    engine.write_text("from ..models.base import DecodingOrganizer\nfrom ..organize.decoding import DECODERS\n"
                      "from ..core.domain import Scene\n")
    found = _problems(engine, "deskorg.mln.engine")
    assert any("(layer 2) imports deskorg.models.base (layer 3)" in p for p in found)
    assert any("imports deskorg.organize.decoding; deskorg.mln may import only" in p for p in found)
    assert len(found) == 3
    gone = tmp_path / "gone.py"  # a relative import that a move left pointing at nothing
    gone.write_text("def f():\n    from .parse import MLN\n")
    assert _problems(gone, "deskorg.models.gone") == ["deskorg.models.gone:2: imports deskorg.models.parse, which does not exist"]


# --- no import cycles between modules ------------------------------------------------------------

def _graph(sources: dict[str, str]) -> dict[str, set[str]]:
    """module -> the deskorg modules it imports, at module level or inside a function (``from pkg import sub``
    is an edge to pkg.sub; a name imported by its string, as the deprecation shims do, is no edge)."""
    graph: dict[str, set[str]] = {}
    for me, text in sources.items():
        is_pkg = text.startswith("#package\n")
        package = me if is_pkg else me.rpartition(".")[0]
        edges = graph.setdefault(me, set())
        for node in ast.walk(ast.parse(text)):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                mod = _from_module(node, package)
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in sources else mod for a in node.names]
            edges.update(m for m in targets if m in sources and m != me)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _sources() -> dict[str, str]:
    return {_module_name(p): ("#package\n" if p.name == "__init__.py" else "") + p.read_text() for p in SOURCES}


def test_no_two_modules_import_each_other():
    cycles = _cycles(_graph(_sources()))
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_cycle_check_finds_a_cycle():
    # a lazy import (inside a function) closes a cycle too: the two modules still depend on each other
    probe = {"deskorg.a": "from .b import x\n", "deskorg.b": "def f():\n    from .a import y\n",
             "deskorg.c": "from . import d\n", "deskorg.d": "import deskorg.e\n", "deskorg.e": "from .c import z\n",
             "deskorg.f": "from .a import z\nimport importlib\nimportlib.import_module('deskorg.f')\n"}
    assert _cycles(_graph(probe)) == [["deskorg.a", "deskorg.b"], ["deskorg.c", "deskorg.d", "deskorg.e"]]


# The house-wide checks; every other test lives in the folder of the package it tests (README, Development).
HOUSE_WIDE = {"test_api.py", "test_benchmarks.py", "test_docs.py", "test_errors.py", "test_fuzz_readers.py",
              "test_layers.py", "test_lint.py"}


def test_tests_mirror_the_packages():
    tests = Path(__file__).resolve().parent
    packages = {p.name for p in PKG.iterdir() if (p / "__init__.py").exists()}
    assert {p.name for p in tests.glob("test_*.py")} == HOUSE_WIDE
    folders = {p.parent.name for p in tests.glob("*/test_*.py")}
    assert folders <= packages, f"test folders without a package: {sorted(folders - packages)}"
    names = [p.name for p in tests.rglob("test_*.py")]
    assert len(names) == len(set(names)), "test file basenames must be unique"
