"""The public API: `__all__` lists exactly the public names `deskorg` exposes."""

import types

import deskorg


def test_all_matches_public_names():
    public = {n for n, v in vars(deskorg).items()
              if not n.startswith("_") and not isinstance(v, types.ModuleType)}
    assert set(deskorg.__all__) - {"__version__"} == public
    assert len(deskorg.__all__) == len(set(deskorg.__all__))


def test_all_is_sorted_and_resolvable():
    names = [n for n in deskorg.__all__ if n != "__version__"]
    assert names == sorted(names, key=str)
    for n in deskorg.__all__:
        assert hasattr(deskorg, n)
