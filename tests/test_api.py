"""The public API: `__all__` lists exactly the public names `deskorg` exposes, and nothing shadows a module."""

import pkgutil
import subprocess
import sys
import types

import pytest

import deskorg


def _defined_public_names() -> set[str]:
    eager = {n for n, v in vars(deskorg).items() if not n.startswith("_") and not isinstance(v, types.ModuleType)}
    return eager | set(deskorg._LAZY) | {"MODEL_NAMES"}


def test_all_matches_public_names():
    assert set(deskorg.__all__) - {"__version__"} == _defined_public_names() - {"__version__"}
    assert len(deskorg.__all__) == len(set(deskorg.__all__))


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
    code = f"import sys, deskorg; print([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_making_a_light_model_loads_no_mln_engine_and_no_scipy():
    # the registry names its models by "module:Class" and imports only the one asked for
    code = ("import sys, deskorg; deskorg.make_model('random'); "
            "print([m for m in sys.modules if m.startswith(('deskorg.mln', 'deskorg.models.mln', 'deskorg.models.forest',"
            " 'scipy', 'sklearn'))])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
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
