"""The joint decoder's quadrant budget as the models' ``quad_slack`` hyper-parameter (docs/decoding.md).

Before, every model decoded with a fixed budget of 0.02 expected quadrant score per object, and relation
terms moved objects across quadrant lines: `bench_guarantee.py --quick` lost 1.1-2.2 points of quadrant
accuracy against the argmax and up to 1.5 points of combined accuracy against the study decoder.  Now the
default is 0: the decoded quadrants are the argmax's, the study decoder's own.
"""

from __future__ import annotations

import pytest

from deskorg.datasets.study import load_study
from deskorg.errors import InvalidParameterError
from deskorg.experiments.run import run_experiment
from deskorg.models import persistence
from deskorg.models.registry import make_model
from deskorg.organize.decoding import QUAD_SLACK, argmax_relations


@pytest.fixture(scope="module")
def person():
    return [s for s in load_study() if s.person == "p01"]


@pytest.mark.parametrize("name", ["forest", "forest-anyk", "mln"])
def test_default_models_decode_with_the_argmax_quadrants(person, name):
    model = make_model(name, modalities="V").fit(person[:20])
    assert model.get_params()["quad_slack"] == QUAD_SLACK == 0.0
    test = [s.unplaced() for s in person[20:]]
    argmax = [argmax_relations(p).quad for p in model.predict_proba(test)]
    assert [r.quad for r in model.predict(test)] == argmax
    assert [s.relations.quad for s in model.organize_counted(test).scenes] == argmax
    # the old fixed budget moves some objects here, so the check above can fail
    assert [r.quad for r in model.set_params(quad_slack=0.02).predict(test)] != argmax


def test_run_experiment_decodes_with_the_models_budget(person):
    def quads(params):
        r = run_experiment(person, "tailored", ["forest"], modalities=["V"], folds=3, seed=0, n_jobs=1,
                           model_params=params)
        a = [a for a in r.aggregates if a["person"] is None][0]
        return a["quad_accuracy"], a["independent_quad_accuracy"]

    dec, ind = quads(None)
    assert dec == ind
    dec, ind = quads({"forest": {"quad_slack": 0.02}})
    assert dec != ind


def test_quad_slack_is_checked_and_saved(person, tmp_path):
    for bad in (-0.1, 1.5, float("inf"), "auto", True):
        with pytest.raises(InvalidParameterError, match="quad_slack"):
            make_model("forest", modalities="V", quad_slack=bad).fit(person[:10])
    model = make_model("forest", modalities="V", quad_slack=0.05).fit(person[:20])
    path = tmp_path / "m.deskorg"
    persistence.save_model(model, path)
    loaded = persistence.load_model(path)
    assert loaded.get_params()["quad_slack"] == 0.05
    test = [s.unplaced() for s in person[20:]]
    assert loaded.predict(test) == model.predict(test)
