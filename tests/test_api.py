"""The public API: `__all__` lists exactly the public names `deskorg` and each subpackage expose, the front door
stays small, old names still work (with a warning), and nothing shadows a module."""

import __future__

import importlib
import json
import pkgutil
import subprocess
import sys
import types
import warnings

import pytest

import deskorg

SUBPACKAGES = ("core", "datasets", "organize", "semantic", "mln", "models", "experiments", "render", "perceive", "robot",
               "web")


def _modules_after(code: str) -> list[str]:
    """The modules a fresh interpreter holds after running ``code``."""
    code += "\nimport json, sys; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out.splitlines()[-1])


def _defined_public_names(module) -> set[str]:
    """The names ``module`` defines (eagerly, or lazily through its ``_LAZY`` map), without submodules."""
    eager = {n for n, v in vars(module).items() if not n.startswith("_") and not isinstance(v, types.ModuleType)
             and not isinstance(v, __future__._Feature)}  # `from __future__ import annotations` binds a name
    return eager | set(getattr(module, "_LAZY", {}))


def test_all_matches_public_names():
    assert set(deskorg.__all__) - {"__version__"} == _defined_public_names(deskorg) | {"MODEL_NAMES"}
    assert len(deskorg.__all__) == len(set(deskorg.__all__))


def test_the_front_door_is_small():
    public = [n for n in deskorg.__all__ if not n.startswith("_")]
    assert len(public) <= 25, public
    for n in ("read_scenes", "write_scenes", "annotate", "make_model", "save_model", "load_model", "load_study",
              "DeskorgError", "InvalidParameterError"):
        assert n in public, n


@pytest.mark.parametrize("name", SUBPACKAGES)
def test_each_subpackage_all_matches_its_public_names(name):
    if name == "perceive":
        pytest.importorskip("cv2")
    if name == "web":
        pytest.importorskip("fastapi")
    pkg = importlib.import_module(f"deskorg.{name}")
    assert sorted(pkg.__all__) == sorted(set(pkg.__all__)), "a name twice"
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # current names never warn
        for n in pkg.__all__:
            assert getattr(pkg, n) is not None, n
    assert set(pkg.__all__) == _defined_public_names(pkg), name
    assert set(pkg.__all__) <= set(dir(pkg))


def test_subpackages_are_light_to_import():
    loaded = _modules_after("import deskorg.models, deskorg.perceive, deskorg.robot, deskorg.datasets, "
                            "deskorg.experiments, deskorg.organize, deskorg.core")
    assert [m for m in ('cv2', 'mujoco', 'scipy', 'sklearn', 'matplotlib') if m in loaded] == []
    from deskorg.models import ForestOrganizer  # no longer an ImportError

    assert ForestOrganizer().get_params()["n_estimators"] == "auto"


def test_old_front_door_names_still_work_for_one_release_with_a_warning():
    from deskorg.models import ForestOrganizer

    with pytest.warns(DeprecationWarning, match="deskorg.ForestOrganizer moved to deskorg.models.ForestOrganizer"):
        assert deskorg.ForestOrganizer is ForestOrganizer
    for old in deskorg._MOVED:
        with pytest.warns(DeprecationWarning):
            value = getattr(deskorg, old)
        assert value is getattr(importlib.import_module(deskorg._MOVED[old]), old), old
        assert old in importlib.import_module(deskorg._MOVED[old]).__all__, old
    for old, new in (("deskorg.simulate", "deskorg.datasets.simulate"), ("deskorg.haptics", "deskorg.perceive.haptics"),
                     ("deskorg.core.datasets", "deskorg.datasets.study")):
        name = next(n for n in importlib.import_module(new).__dict__ if not n.startswith("_"))
        with pytest.warns(DeprecationWarning, match=f"{old}.{name} moved to {new}.{name}"):
            assert getattr(importlib.import_module(old), name) is getattr(importlib.import_module(new), name)
    with pytest.warns(DeprecationWarning, match="deskorg.relations is now deskorg.core.annotate_relations"):
        assert deskorg.relations is deskorg.core.annotate_relations
    with pytest.warns(DeprecationWarning, match="deskorg.tally is now deskorg.core.count_correct"):
        assert deskorg.tally is deskorg.core.count_correct
    with pytest.raises(AttributeError):
        deskorg.no_such_name  # noqa: B018


def test_misleading_names_were_mended_and_the_old_ones_warn():
    from deskorg.core import metrics, packing
    from deskorg.core.annotation import annotate_relations
    from deskorg.models import RandomOrganizer, capabilities
    from deskorg.organize import constraints
    from deskorg.perceive import confidence, haptics

    # two GAPs of different sizes, two footprints of different kinds: each has its own name now
    assert constraints.LAYOUT_GAP != packing.PACKING_GAP
    with pytest.warns(DeprecationWarning, match="GAP is now deskorg.core.packing.PACKING_GAP"):
        assert packing.GAP == packing.PACKING_GAP
    with pytest.warns(DeprecationWarning, match="footprint is now deskorg.organize.constraints.footprint_size"):
        assert constraints.footprint is constraints.footprint_size
    with pytest.warns(DeprecationWarning, match="tally is now deskorg.core.metrics.count_correct"):
        assert metrics.tally is metrics.count_correct
    import deskorg.core.annotation as annotation

    with pytest.warns(DeprecationWarning):
        assert annotation.relations is annotate_relations
    # check_params checks; checked_modalities returns the modality string
    model = RandomOrganizer(modalities="vh")
    assert model.check_params() is None and model.checked_modalities() == "HV"
    # the capabilities function reads the `provides` attribute (no attribute of the same name)
    assert not hasattr(RandomOrganizer, "capabilities") and capabilities(model) == frozenset()
    # one low-confidence threshold for both senses
    assert haptics.LOW_CONFIDENCE is confidence.LOW_CONFIDENCE


def test_all_is_sorted_and_resolvable():
    names = [n for n in deskorg.__all__ if n != "__version__"]
    assert names == sorted(names, key=str)
    for n in deskorg.__all__:
        assert hasattr(deskorg, n), n
    assert "no_such_name" not in dir(deskorg)


def test_no_public_name_shadows_a_module():
    modules = {m.name for m in pkgutil.iter_modules(deskorg.__path__)} - {"__main__"}
    assert not modules & set(deskorg.__all__)
    for sub in modules:
        __import__(f"deskorg.{sub}")
        assert isinstance(getattr(deskorg, sub), types.ModuleType), sub


def test_model_names_follow_the_registry(monkeypatch):
    from deskorg.models import registry

    monkeypatch.setitem(registry.MODELS, "extra", registry.MODELS["random"])
    assert deskorg.MODEL_NAMES[-1] == "extra"


def test_import_is_light():
    heavy = ("sklearn", "matplotlib", "fastapi", "cv2", "mujoco", "shapely")
    loaded = _modules_after("import deskorg")
    assert [m for m in heavy if m in loaded] == []


def test_making_a_light_model_loads_no_mln_engine_and_no_scipy():
    # the registry names its models by "module:Class" and imports only the one asked for
    loaded = _modules_after("import deskorg; deskorg.make_model('random')")
    assert [m for m in loaded if m.startswith(('deskorg.mln', 'deskorg.models.mln', 'deskorg.models.forest', 'scipy',
                                               'sklearn'))] == []
    from deskorg.models.registry import model_class, model_name

    model = deskorg.make_model("mln")
    assert model_name(model) == "mln" and model_class("mln") is type(model)


def test_old_paths_of_the_desk_mln_still_work_with_a_deprecation_warning():
    import warnings

    import deskorg.mln
    from deskorg.models.mln import MLNOrganizer

    with pytest.warns(DeprecationWarning, match="deskorg.mln.MLNOrganizer moved to deskorg.models.mln"):
        assert deskorg.mln.MLNOrganizer is MLNOrganizer
    with pytest.warns(DeprecationWarning, match="deskorg.mln.desk.desk_mln moved"):
        from deskorg.mln.desk import desk_mln  # noqa: F401
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from deskorg.mln import parse_mln  # noqa: F401 - the engine's own names do not warn
    with pytest.raises(AttributeError):
        deskorg.mln.no_such_name  # noqa: B018


# ------------------------------------------------------------------------------------------- the API reference
ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def test_every_subpackage_has_an_api_reference_page():
    pages = {p.stem: p.read_text(encoding="utf-8") for p in (ROOT / "docs" / "api").glob("*.md")}
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for pkg in sorted(p.parent.name for p in (ROOT / "src" / "deskorg").glob("*/__init__.py")):
        if pkg == "cli":  # the command line's reference is `deskorg --help`
            continue
        assert f"::: deskorg.{pkg}\n" in pages.get(pkg, ""), f"docs/api/{pkg}.md should render ::: deskorg.{pkg}"
        assert f"api/{pkg}.md" in nav, f"mkdocs.yml's nav lacks api/{pkg}.md"


@pytest.mark.slow  # 31 s on a loaded 2-core machine (5 s of CPU)
def test_the_api_reference_builds_strictly(tmp_path):
    if importlib.util.find_spec("mkdocstrings") is None:
        pytest.fail("mkdocs and mkdocstrings are not installed: install the test extra (pip install -e '.[test]')")
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(ROOT / "mkdocs.yml"),
                        "-d", str(site)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    models = (site / "api" / "models" / "index.html").read_text(encoding="utf-8")
    # the docstrings themselves are there, not only the headings
    assert 'id="deskorg.models.registry.make_model"' in models and "A new, unfitted model by registry name" in models
    assert 'id="deskorg.errors.NotFoundError"' in (site / "api" / "deskorg" / "index.html").read_text(encoding="utf-8")


# ---------------------------------------------------------------------------------------- release discipline
def test_every_deprecation_names_the_release_that_removes_it():
    import ast

    found = []
    for path in sorted((ROOT / "src" / "deskorg").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and node.args and "DeprecationWarning" in ast.unparse(node) and \
                    getattr(node.func, "attr", "") == "warn":
                message = ast.unparse(node.args[0])
                if "REMOVED_IN" not in message and "removed_in" not in message:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not found, f"say when the old name goes (deskorg._deprecated.REMOVED_IN): {found}"
    from deskorg._deprecated import REMOVED_IN

    with pytest.warns(DeprecationWarning, match=f"goes in deskorg {REMOVED_IN}"):
        deskorg.ForestOrganizer  # noqa: B018
    with pytest.warns(DeprecationWarning, match=f"goes in deskorg {REMOVED_IN}"):
        importlib.import_module("deskorg.mln").Database  # noqa: B018
    assert f"## {REMOVED_IN}" not in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8"), \
        f"{REMOVED_IN} is released: remove the names deprecated for it, then raise REMOVED_IN"


def test_the_version_is_one_and_the_changelog_has_it():
    import tomllib

    from deskorg._version import VERSION, version

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "deskorg._version.VERSION"}
    assert version() == VERSION and deskorg.__version__ == VERSION
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert "## Unreleased" in changelog and f"\n## {VERSION} " in changelog, "CHANGELOG.md: a section per release"
