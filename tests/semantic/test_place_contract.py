"""One contract for every registered place learner (deskorg.semantic.registry): scikit-learn's estimator
conventions and the PlaceLearner protocol.  A learner registered later is covered without a new test."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

import deskorg.semantic as semantic
from deskorg.errors import DeskorgError, InvalidParameterError
from deskorg.semantic.places import PlaceLearner
from deskorg.semantic.registry import DEFAULT_PLACE_LEARNER, PLACE_LEARNERS, make_place_learner, place_learner_class

X = ["banana", "apple", "toy car", "teddy bear", "pear"]
Y = ["bowl", "bowl", "box", "box", "bowl"]
FAST = {"forest": {"n_estimators": 5}}


@pytest.fixture(params=sorted(PLACE_LEARNERS))
def name(request):
    return request.param


def _learner(name, encoder=None, **params):
    return make_place_learner(name, **{**FAST.get(name, {}), "encoder": encoder, **params})


def test_every_learner_is_a_place_learner_with_declared_parameters(name):
    m = _learner(name)
    assert isinstance(m, PlaceLearner) and type(m).__name__ in semantic.__all__
    params = m.get_params()
    assert set(type(m)._parameter_constraints) == set(params)
    for p in params:
        bad = _learner(name).set_params(**{p: object()})
        with pytest.raises(InvalidParameterError, match=p):
            bad.check_params()
    with pytest.raises(InvalidParameterError, match="no parameter 'nope'"):
        m.set_params(nope=1)


def test_a_bad_value_fails_at_fit_naming_it_before_any_encoding(name):
    # the encoder is never reached: a bad template would otherwise fail deep inside the formatting
    m = _learner(name).set_params(**({"templates": ("no placeholder",)} if "templates" in _learner(name).get_params()
                                     else {"members": ("nope",)}))
    with pytest.raises(InvalidParameterError) as e:
        m.fit(X, Y)
    assert isinstance(e.value, DeskorgError)


def test_clone_round_trips_and_predict_before_fit_is_refused(name):
    m = _learner(name)
    c = clone(m)
    assert c is not m and c.get_params().keys() == m.get_params().keys()
    with pytest.raises(NotFittedError):
        m.predict(["pear"])


def test_fit_predict_on_a_small_scene(name, encoder):
    m = _learner(name, encoder=encoder).fit(X[:4], Y[:4], unlabeled=["pear", "doll"], places=["bowl", "box"])
    p = m.predict_proba(["pear", "doll"])
    assert p.shape == (2, len(m.classes_)) and np.allclose(p.sum(1), 1, atol=1e-6)
    assert list(m.classes_) == sorted(m.classes_) or name == "explained"
    if name != "forest":  # five trees on four examples (docs/semantic.md: the forest is weak on so few)
        assert list(m.predict(["pear", "doll"])) == ["bowl", "box"]


def test_the_registry_names_resolve_and_the_cli_offers_them():
    from click.testing import CliRunner

    from deskorg.cli import main

    assert DEFAULT_PLACE_LEARNER == next(iter(PLACE_LEARNERS))
    for n in PLACE_LEARNERS:
        assert issubclass(place_learner_class(n), PlaceLearner)
    with pytest.raises(DeskorgError, match="expected one of explained"):
        place_learner_class("llm")
    r = CliRunner().invoke(main, ["tidy", "--help"])
    assert all(n in r.output for n in PLACE_LEARNERS)
