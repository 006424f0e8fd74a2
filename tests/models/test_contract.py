"""One contract for every registered model: scikit-learn's estimator conventions and deskorg's organizer interface.

A model registered later is covered without a new test (the parametrisation reads the registry).
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import GridSearchCV, KFold, cross_val_score
from sklearn.utils import get_tags

from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import Desk, Scene
from deskorg.datasets.study import load_study
from deskorg.errors import DeskorgError, InvalidParameterError
from deskorg.models.base import DECODES, Organizer, capabilities
from deskorg.models.persistence import load_model, save_model
from deskorg.models.random import place_uniform
from deskorg.models.registry import MODELS, make_model

# a grid value per model that differs from its default and is cheap to fit
GRID = {"forest": ("n_estimators", [3, 5]), "forest-anyk": ("n_estimators", [3, 5]),
        "random": ("random_state", [1, 2]), "mln": ("sigma", [0.5, 2.0])}
FAST = {"forest": {"n_estimators": 5}, "forest-anyk": {"n_estimators": 5}, "mln": {"max_iter": 200}}


@pytest.fixture(scope="module")
def scenes():
    data = load_study()
    person = data[0].person
    return [s for s in data if s.person == person][:12]


@pytest.fixture(scope="module")
def odd_scenes():
    """Not our generator's shape: 4 catalogue objects scattered uniformly (overlaps allowed) on a small desk."""
    rng = np.random.default_rng(11)
    items = load_catalogue()
    out = []
    for n in range(12):
        objs = tuple(instance(items[int(i)], f"x{j}") for j, i in enumerate(rng.choice(len(items), 4)))
        out.append(place_uniform(Scene(f"odd{n}", objs, Desk(1.0, 0.5)), rng))
    return out


@pytest.fixture(params=sorted(MODELS))
def name(request):
    return request.param


def _model(name, **params):
    return make_model(name, **{**FAST.get(name, {}), **params})


def test_every_model_is_an_organizer_with_declared_parameters(name):
    m = _model(name)
    assert isinstance(m, Organizer)
    params = m.get_params()
    # every hyper-parameter is declared, so check_params checks each one
    assert set(type(m)._parameter_constraints) == set(params)
    for p in params:
        bad = _model(name).set_params(**{p: object()})
        with pytest.raises(InvalidParameterError, match=p):
            bad.check_params()


def test_a_bad_value_fails_at_fit_naming_it(name, scenes):
    # e.g. random used to accept modalities=5 and fail later with AttributeError
    with pytest.raises(InvalidParameterError, match=r"modalities 5: expected a string of S, H, U, V"):
        _model(name, modalities=5).fit(scenes)
    assert issubclass(InvalidParameterError, DeskorgError) and issubclass(InvalidParameterError, ValueError)


def test_clone_and_params_round_trip(name):
    m = _model(name, random_state=3)
    c = clone(m)
    assert c is not m and c.get_params() == m.get_params()
    assert c.set_params(random_state=4) is c and c.random_state == 4 and m.random_state == 3
    with pytest.raises(ValueError, match="no parameter 'nope'"):
        c.set_params(nope=1)
    assert repr(m).startswith(f"{type(m).__name__}(") and "random_state=3" in repr(m)


def test_fit_returns_self_and_unfitted_use_is_refused_honestly(name, scenes):
    m = _model(name)
    tags = get_tags(m)
    if tags.requires_fit:
        with pytest.raises(NotFittedError):
            m.predict(scenes[:2])
    else:  # random learns nothing: it predicts before fit, and says so in its tags
        assert len(m.predict(scenes[:2])) == 2
    assert m.fit(scenes) is m
    assert m.n_scenes_ == len(scenes)
    rel = m.predict(scenes[:3])
    assert len(rel) == 3 and all(set(r.quad) == set(s.ids) for r, s in zip(rel, scenes))
    placed = m.organize([s.unplaced() for s in scenes[:2]])
    assert all(s.placed for s in placed)
    assert 0.0 <= m.score(scenes) <= 1.0


@pytest.mark.slow
def test_cross_val_score_and_grid_search(name, scenes):
    data = np.array(scenes, dtype=object)
    scores = cross_val_score(_model(name), data, cv=KFold(3))
    assert scores.shape == (3,) and ((scores >= 0) & (scores <= 1)).all()
    param, values = GRID[name]
    gs = GridSearchCV(_model(name), {param: values}, cv=KFold(2)).fit(data)
    assert gs.best_params_[param] in values
    assert len(gs.best_estimator_.predict(scenes[:2])) == 2


def test_save_load_round_trip_predicts_the_same(name, scenes, tmp_path):
    m = _model(name).fit(scenes)
    path = tmp_path / f"{name}.model"
    save_model(m, path)
    back = load_model(path)
    assert type(back) is type(m) and back.get_params() == m.get_params()
    assert back.predict(scenes[:4]) == m.predict(scenes[:4])


def test_organize_counted_agrees_with_organize(name, scenes):
    m = _model(name).fit(scenes)
    blind = [s.unplaced() for s in scenes[:3]]
    res = m.organize_counted(blind)
    assert [s.relations for s in res.scenes] == [s.relations for s in m.organize(blind)]
    assert 0 <= res.resolved <= res.conflicts
    assert (res.method is not None) == (DECODES in capabilities(m))


def test_fit_predict_and_round_trip_on_data_of_another_shape(name, odd_scenes, tmp_path):
    m = _model(name).fit(odd_scenes[:9])
    rel = m.predict(odd_scenes[9:])
    assert [set(r.quad) for r in rel] == [set(s.ids) for s in odd_scenes[9:]]
    assert all(len(r.dir) == 4 * 3 for r in rel)
    save_model(m, tmp_path / "odd.model")
    assert load_model(tmp_path / "odd.model").predict(odd_scenes[9:]) == rel
