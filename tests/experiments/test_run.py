"""Experiments: folds, protocols, aggregates, tests and the results files."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from test_run_doubles import (
    DOUBLES,
    BuggyOrganizer,
    CoinOrganizer,
    DecodingOrganizer,
    FixedKOrganizer,
    MajorityOrganizer,
)

import deskorg
import deskorg.datasets
import deskorg.errors
from deskorg.experiments.run import (
    QUICK,
    Results,
    aggregate_folds,
    default_comparisons,
    kfold_indices,
    load_results,
    parse_modality_list,
    parse_model_list,
    run_experiment,
    write_results,
)
from deskorg.experiments.stats import mean_ci, welch


@pytest.fixture(scope="module")
def study():
    return deskorg.simulate_study(participants=3, scenes=10, objects=5, seed=1)


def run(scenes, protocol="tailored", models=None, modalities=("V", "HV", "HUV"), folds=3, **kw):
    return run_experiment(scenes, protocol, models or DOUBLES, modalities=modalities, folds=folds, seed=kw.pop("seed", 0),
                          n_jobs=kw.pop("n_jobs", 1), **kw)


def compared(r: Results) -> dict:
    d = json.loads(r.to_json())
    d.pop("run")
    return d


# --- folds -----------------------------------------------------------------------------------

@pytest.mark.parametrize("n,k", [(10, 3), (30, 5), (7, 7), (5, 2)])
def test_kfold_partitions_and_is_balanced(n, k):
    folds = kfold_indices(n, k, 3, "x")
    assert sorted(np.concatenate(folds).tolist()) == list(range(n))
    sizes = [len(f) for f in folds]
    assert max(sizes) - min(sizes) <= 1
    assert all(np.all(np.diff(f) > 0) for f in folds)


def test_kfold_depends_on_seed_and_key_only():
    a = kfold_indices(30, 5, 0, "p01")
    assert all(np.array_equal(x, y) for x, y in zip(a, kfold_indices(30, 5, 0, "p01")))
    assert not all(np.array_equal(x, y) for x, y in zip(a, kfold_indices(30, 5, 1, "p01")))
    assert not all(np.array_equal(x, y) for x, y in zip(a, kfold_indices(30, 5, 0, "p02")))


def test_kfold_rejects_too_few_scenes():
    with pytest.raises(ValueError, match="4 scenes cannot be split into 5 folds"):
        kfold_indices(4, 5, 0)
    with pytest.raises(ValueError, match="at least 2"):
        kfold_indices(4, 1, 0)


# --- protocols -------------------------------------------------------------------------------

def test_tailored_grid_covers_every_person_fold_model_and_modality(study):
    r = run(study)
    persons = sorted({s.person for s in study})
    assert len(r.folds) == len(persons) * 3 * 2 * 3 and not r.skipped
    for p in persons:
        for model in DOUBLES:
            recs = [f for f in r.folds if f["person"] == p and f["model"] == model and f["modalities"] == "HV"]
            assert sorted(f["fold"] for f in recs) == [0, 1, 2]
            # the test folds partition the person's scenes, training on the rest
            assert sum(f["n"] for f in recs) == 10
            assert all(f["n"] + f["train"] == 10 for f in recs)
    assert {f["protocol"] for f in r.folds} == {"tailored"}


def test_aggregates_are_fold_means_with_t_intervals(study):
    r = run(study)
    pooled = r.aggregate("tailored", "majority", "HUV")
    recs = [f for f in r.folds if f["model"] == "majority" and f["modalities"] == "HUV"]
    ci = mean_ci([f["accuracy"] for f in recs])
    assert pooled["n"] == 9 and pooled["person"] is None
    assert pooled["accuracy"] == pytest.approx(ci.mean)
    assert pooled["ci95"] == pytest.approx([ci.low, ci.high])
    assert pooled["ci95"][0] <= pooled["accuracy"] <= pooled["ci95"][1]
    counts = {k: sum(f[k] for f in recs) for k in ("quad_correct", "quad_total", "rel_correct", "rel_total")}
    assert pooled["pooled_accuracy"] == pytest.approx(
        (counts["quad_correct"] + counts["rel_correct"]) / (counts["quad_total"] + counts["rel_total"]))
    one = r.aggregate("tailored", "majority", "HUV", person="p02")
    assert one["n"] == 3
    assert one["accuracy"] == pytest.approx(np.mean([f["accuracy"] for f in recs if f["person"] == "p02"]))


def test_combined_accuracy_weighs_quadrants_and_pairs(study):
    r = run(study, models={"majority": MajorityOrganizer()}, modalities=("HUV",))
    for f in r.folds:
        # 5 objects: 5 quadrants and 10 pairs per scene
        assert f["quad_total"] == 5 * f["n"] and f["rel_total"] == 10 * f["n"]
        assert f["accuracy"] == pytest.approx((f["quad_correct"] + f["rel_correct"]) / (15 * f["n"]))
        assert min(f["quad_accuracy"], f["rel_accuracy"]) <= f["accuracy"] <= max(f["quad_accuracy"],
                                                                                  f["rel_accuracy"])


def test_a_learner_beats_chance_and_modalities_matter(study):
    r = run(study, modalities=("V", "HUV"))
    learned = r.aggregate("tailored", "majority", "HUV")["accuracy"]
    chance = r.aggregate("tailored", "random", "HUV")["accuracy"]
    assert learned > chance + 0.1
    t = next(t for t in r.tests if t["a"]["model"] == "random")
    assert t["b"] == {"model": "majority", "modalities": "HUV"} and t["t"] > 0 and t["p"] < 0.05


@pytest.mark.slow
def test_same_seed_same_results_any_jobs(study):
    a = run(study, seed=4)
    assert compared(a) == compared(run(study, seed=4))
    assert compared(a) == compared(run(study, seed=4, n_jobs=2))
    assert compared(a) != compared(run(study, seed=5))


def test_generalized_pools_everyone(study):
    r = run(study, "generalized", folds=5)
    assert {f["person"] for f in r.folds} == {None}
    recs = [f for f in r.folds if f["model"] == "majority" and f["modalities"] == "V"]
    assert len(recs) == 5 and sum(f["n"] for f in recs) == len(study)
    assert all(a["person"] is None for a in r.aggregates)


def test_lopo_holds_out_one_person(study):
    r = run(study, "lopo")
    recs = [f for f in r.folds if f["model"] == "majority" and f["modalities"] == "V"]
    assert sorted(f["person"] for f in recs) == ["p01", "p02", "p03"]
    assert all(f["n"] == 10 and f["train"] == 20 for f in recs)
    assert r.aggregate("lopo", "majority", "V")["n"] == 3
    assert r.aggregate("lopo", "majority", "V", person="p01")["ci95"] == [None, None] or \
        all(math.isnan(x) for x in r.aggregate("lopo", "majority", "V", person="p01")["ci95"])


def test_several_protocols_in_one_run(study):
    r = run(study, ["tailored", "generalized"], modalities=("HV",))
    assert {a["protocol"] for a in r.aggregates} == {"tailored", "generalized"}
    assert r.config["protocols"] == ["tailored", "generalized"]


def test_noise_protocol_simulates_and_skips_what_a_model_cannot_do():
    models = {"majority": MajorityOrganizer(), "fixedk": FixedKOrganizer()}
    r = run_experiment(None, "noise", models, modalities=("HUV",), folds=2, seed=0, n_jobs=1, noise_levels=(0.0, 0.25),
                       noise_scenes=8)
    assert sorted({f["noise"] for f in r.folds}) == [0.0, 0.25]
    assert {f["model"] for f in r.folds} == {"majority"}
    # the synthetic scenes have 6-9 objects: the fixed-K model is skipped with its reason, per fold
    assert len(r.skipped) == 4 and all("fixed K" in s["error"] and s["model"] == "fixedk" for s in r.skipped)
    assert r.aggregate("noise", "majority", "HUV", noise=0.25) is not None
    assert r.aggregate("noise", "fixedk", "HUV", noise=0.25) is None
    assert r.config["noise_levels"] == [0.0, 0.25] and r.config["noise_scenes"] == 8


def test_noise_protocol_on_given_data_corrupts_attributes_only(study):
    r = run(study, "noise", models={"majority": MajorityOrganizer()}, modalities=("HUV",), noise_levels=(0.0, 1.0))
    clean = r.aggregate("noise", "majority", "HUV", noise=0.0)["accuracy"]
    noisy = r.aggregate("noise", "majority", "HUV", noise=1.0)["accuracy"]
    assert clean > noisy  # at p = 1 every attribute is wrong in both training and test scenes


def test_conflicts_recorded_when_the_model_reports_them(study):
    r = run(study, models={"dec": DecodingOrganizer(), "maj": MajorityOrganizer()}, modalities=("V",))
    for f in r.folds:
        assert f["conflicts"] == (f["n"] if f["model"] == "dec" else None)
    assert r.aggregate("tailored", "dec", "V")["resolved"] == len(study)
    assert r.aggregate("tailored", "maj", "V")["conflicts"] is None


def test_people_restricts_the_grid(study):
    r = run(study, people=2)
    assert sorted({f["person"] for f in r.folds}) == ["p01", "p02"]
    r = run(study, people=["p03"])
    assert {f["person"] for f in r.folds} == {"p03"}
    with pytest.raises(ValueError, match="p09 not in the data"):
        run(study, people=["p09"])


def test_quick_preset_is_small(study):
    r = run_experiment(study, "tailored", DOUBLES, seed=0, n_jobs=1, **QUICK)
    assert len(r.folds) == QUICK["people"] * QUICK["folds"] * len(DOUBLES) * len(QUICK["modalities"]) <= 24


# --- statistics ------------------------------------------------------------------------------

def test_default_comparisons_are_the_studys():
    comps = default_comparisons(["forest", "random"], ["H", "U", "V", "HU", "HV", "UV", "HUV"])
    assert comps == [(("forest", "V"), ("forest", "HV")), (("forest", "HV"), ("forest", "HUV")),
                     (("forest", "U"), ("forest", "HU")), (("random", "HUV"), ("forest", "HUV"))]
    assert default_comparisons(["forest"], ["V", "HV"]) == [(("forest", "V"), ("forest", "HV"))]


def test_tests_are_welch_over_fold_accuracies(study):
    r = run(study)
    t = next(t for t in r.tests if t["label"] == "majority V -> majority HV")
    a = [f["accuracy"] for f in r.folds if f["model"] == "majority" and f["modalities"] == "V"]
    b = [f["accuracy"] for f in r.folds if f["model"] == "majority" and f["modalities"] == "HV"]
    w = welch(a, b)
    assert (t["t"], t["dof"], t["p"], t["n_a"], t["n_b"]) == (w.t, w.dof, w.p, 9, 9)


def test_custom_comparisons(study):
    r = run(study, comparisons=["majority:HUV,random:V".split(",")])
    assert [t["label"] for t in r.tests] == ["majority HUV -> random V"]
    with pytest.raises(ValueError, match="forest:V is not in the run"):
        run(study, comparisons=[("forest:V", "majority:V")])


# --- errors -----------------------------------------------------------------------------------

def test_bad_configuration_fails_before_training(study):
    with pytest.raises(ValueError, match="expected one of"):
        parse_model_list("forest,nosuchmodel")
    with pytest.raises(ValueError, match="'X' is not a modality"):
        parse_modality_list("V,HX")
    with pytest.raises(ValueError, match="protocol 'loo' is not known"):
        run(study, "loo")
    with pytest.raises(ValueError, match="person p01: 10 scenes cannot be split into 11 folds"):
        run(study, folds=11)
    with pytest.raises(ValueError, match="need scenes"):
        run(None, "tailored")
    with pytest.raises(ValueError, match="n_jobs"):
        run(study, n_jobs=0)


def test_unannotated_or_anonymous_scenes_are_refused(study):
    bare = [replace(study[0], relations=None)] + study[1:]
    with pytest.raises(ValueError, match=f"scene {study[0].scene}: no relations"):
        run(bare, "generalized")
    anon = [replace(s, person=None) for s in study]
    with pytest.raises(ValueError, match="no person"):
        run(anon)
    run(anon, "generalized")  # pooled needs no person


def test_a_bug_stops_the_run_and_total_failure_is_an_error(study):
    with pytest.raises(TypeError, match="a bug"):
        run(study, models={"buggy": BuggyOrganizer()})
    mixed = study + deskorg.datasets.simulate_synthetic(6, seed=0)
    with pytest.raises(deskorg.errors.UnsupportedConditionError, match="every fit failed.*fixed K"):
        run(mixed, "generalized", models={"fixedk": FixedKOrganizer()})


class _BadValueOrganizer(MajorityOrganizer):
    def predict(self, scenes):
        raise ValueError("a real bug that happens to be a ValueError")


def test_only_an_unsupported_condition_is_recorded_as_skipped(study):
    # a ValueError used to be recorded as a skipped cell; now only UnsupportedConditionError is
    with pytest.raises(ValueError, match="a real bug"):
        run(study, "generalized", models={"bad": _BadValueOrganizer(), "majority": MajorityOrganizer()})


@pytest.mark.slow
def test_noise_protocol_records_why_the_fixed_k_forest_is_skipped():
    # the synthetic scenes have 6-9 objects: the study's forest cannot take them, forest-anyk can
    r = run_experiment(None, "noise", {"forest": {"n_estimators": 3}, "forest-anyk": {"n_estimators": 3}}, modalities=("V",),
                       folds=2, seed=0, noise_levels=(0.0,), noise_scenes=4, n_jobs=1)
    assert r.skipped and all(s["model"] == "forest" for s in r.skipped)
    assert all(s["error"].startswith("UnsupportedConditionError: forest: the training scenes have")
               and "forest-anyk" in s["error"] for s in r.skipped)
    assert {f["model"] for f in r.folds} == {"forest-anyk"}


# --- files ------------------------------------------------------------------------------------

def test_results_files(study, tmp_path):
    r = run(study, "tailored", models={"majority": MajorityOrganizer(), "fixedk": FixedKOrganizer(),
                                       "random": CoinOrganizer()}, source="study.jsonl")
    paths = write_results(r, tmp_path)
    d = json.loads((tmp_path / "results.json").read_text())
    for key in ("config", "version", "folds", "aggregates", "tests"):
        assert key in d
    assert d["version"] == deskorg.__version__ and d["config"]["data"]["source"] == "study.jsonl"
    for a in d["aggregates"]:
        assert {"protocol", "model", "modalities", "person", "accuracy", "ci95", "quad_accuracy", "rel_accuracy",
                "n"} <= set(a)
    assert all({"a", "b", "t", "dof", "p"} <= set(t) for t in d["tests"])
    assert len(d["run"]["timings"]) == len(d["folds"])
    # each fit's CPU (fit + predict in its worker) is kept beside the wall times, and summed
    assert all(t["cpu_seconds"] > 0 for t in d["run"]["timings"])
    assert d["run"]["cpu_seconds"] == pytest.approx(sum(t["cpu_seconds"] for t in d["run"]["timings"]))
    rows = (tmp_path / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + len(r.folds) + len(r.skipped)
    assert "fit_seconds" in rows[0].split(",")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.csv", "results.json"]  # no temp files left
    assert compared(load_results(paths[0])) == compared(r)


def test_aggregate_folds_orders_pooled_first(study):
    r = run(study, modalities=("V",))
    aggs = aggregate_folds(r.folds)
    assert [(a["model"], a["person"]) for a in aggs][:4] == [("majority", None), ("majority", "p01"),
                                                              ("majority", "p02"), ("majority", "p03")]


# --- the real models --------------------------------------------------------------------------

def test_registry_names_run():
    names = parse_model_list("random")
    scenes = deskorg.simulate_study(participants=2, scenes=4, objects=4, seed=2)
    r = run_experiment(scenes, "tailored", names, modalities=("V",), folds=2, seed=0, n_jobs=1)
    assert len(r.folds) == 4 and 0 <= r.aggregate("tailored", "random", "V")["accuracy"] <= 1


def test_model_params_reach_registry_models():
    scenes = deskorg.simulate_study(participants=1, scenes=4, objects=4, seed=2)
    with pytest.raises(ValueError, match="no parameter bogus"):
        run_experiment(scenes, "tailored", ["random"], modalities=("V",), folds=2, n_jobs=1, model_params={"random": {"bogus": 1}})
    with pytest.raises(ValueError, match="set by the grid"):
        run_experiment(scenes, "tailored", ["random"], modalities=("V",), folds=2, n_jobs=1,
                       model_params={"random": {"random_state": 1}})
    with pytest.raises(ValueError, match="not a registry model of this run"):
        run_experiment(scenes, "tailored", ["random"], modalities=("V",), folds=2, n_jobs=1, model_params={"forest": {}})
    # a bad value fails before the grid, not as a skipped record per fit
    with pytest.raises(ValueError, match="n_estimators 'abc'"):
        run_experiment(scenes, "tailored", ["forest"], modalities=("V",), folds=2, n_jobs=1,
                       model_params={"forest": {"n_estimators": "abc"}})


def test_forest_runs_in_the_grid_with_either_decoder():
    # the earlier generator's person of seed 2 organises by what HV sees (a study-population person may not)
    scenes = deskorg.simulate_study(participants=1, scenes=6, objects=4, seed=2, population="uniform")
    r = run_experiment(scenes, "tailored", ["forest", "random"], modalities=("HV",), folds=2, n_jobs=1,
                       model_params={"forest": {"decode": "study", "n_estimators": 5}})
    assert not r.skipped and r.config["model_params"] == {"forest": {"decode": "study", "n_estimators": 5}}
    assert all(f["conflicts"] is not None for f in r.folds if f["model"] == "forest")
    assert r.aggregate("tailored", "forest", "HV")["accuracy"] > r.aggregate("tailored", "random", "HV")["accuracy"]


def test_both_scorings_in_every_fold_and_aggregate():
    from deskorg.core.metrics import score_scenes
    from deskorg.models.registry import make_model
    from deskorg.organize.decoding import argmax_relations

    scenes = deskorg.simulate_study(participants=1, scenes=6, objects=4, seed=4)
    r = run_experiment(scenes, "tailored", ["forest", "random"], modalities=("HV",), folds=2, n_jobs=1,
                       model_params={"forest": {"n_estimators": 5}})
    for f in r.folds:
        for k in ("independent_accuracy", "independent_quad_accuracy", "independent_rel_accuracy"):
            assert 0.0 <= f[k] <= 1.0
        if f["model"] == "random":  # no per-label probabilities: the same figure for both
            assert (f["independent_accuracy"], f["independent_quad_accuracy"]) == (f["accuracy"], f["quad_accuracy"])
    # the forest's independent figure is its own argmax, scored before decoding, recomputed here
    fold = next(f for f in r.folds if f["model"] == "forest" and f["fold"] == 0)
    test_idx = kfold_indices(len(scenes), 2, 0, "tailored", "p01")[0]
    test = [scenes[i] for i in test_idx]
    train = [s for i, s in enumerate(scenes) if i not in set(test_idx)]
    m = make_model("forest", modalities="HV", n_estimators=5, random_state=fold["random_state"]).fit(train)
    ind = score_scenes(test, [argmax_relations(p) for p in m.predict_proba([s.unplaced() for s in test])])
    assert fold["independent_accuracy"] == pytest.approx(ind.accuracy)
    assert fold["independent_quad_accuracy"] == pytest.approx(ind.quad_accuracy)
    dec = score_scenes(test, m.predict([s.unplaced() for s in test]))
    assert fold["accuracy"] == pytest.approx(dec.accuracy)
    agg = r.aggregate("tailored", "forest", "HV")
    folds = [f["independent_accuracy"] for f in r.folds if f["model"] == "forest"]
    assert agg["independent_accuracy"] == pytest.approx(np.mean(folds))
    assert len(agg["independent_ci95"]) == 2
    assert "independent_accuracy" in r.csv_text().splitlines()[0]


def test_scoring_picks_what_the_tests_compare(study):
    dec = run(study, models=DOUBLES, folds=2)
    ind = run(study, models=DOUBLES, folds=2, scoring="independent")
    assert dec.config["scoring"] == "decoded" and ind.config["scoring"] == "independent"
    assert dec.folds == ind.folds  # both scorings are recorded either way
    assert all(t["scoring"] == "independent" for t in ind.tests)
    with pytest.raises(ValueError, match="scoring 'best' is not known; expected one of decoded, independent"):
        run(study, models=DOUBLES, folds=2, scoring="best")


def test_jobs_of_every_kind_are_spread_over_the_run():
    # the progress bar's time left comes from the rate so far: a slow kind's jobs must not all come last
    from types import SimpleNamespace

    from deskorg.experiments.run import dispatch_order

    jobs = [SimpleNamespace(protocol="tailored", model=m) for m in ["forest"] * 4 + ["mln"] * 4 + ["random"] * 4]
    jobs += [SimpleNamespace(protocol="generalized", model=m) for m in ("forest", "mln", "random")]
    order = dispatch_order(jobs)
    assert sorted(order) == list(range(len(jobs)))
    kinds = [(jobs[n].protocol, jobs[n].model) for n in order]
    assert kinds[:3] == [("tailored", "forest"), ("tailored", "mln"), ("tailored", "random")]
    # the three pooled (generalized) jobs sit in the middle, not at the end
    where = [i for i, k in enumerate(kinds) if k[0] == "generalized"]
    assert where == [6, 7, 8], kinds
