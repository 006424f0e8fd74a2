"""Power analysis: seeded, nested designs, monotone where the effect is strong, clear errors."""

from __future__ import annotations

import json

import pytest

from deskorg.core.scenefile import dumps_scene
from deskorg.datasets.simulate import Population, simulate_study
from deskorg.experiments.power import parse_comparisons, power_analysis, write_power

SMALL = dict(scenes=6, objects=5, model="forest", model_params={"n_estimators": 5}, n_jobs=1)
#: people who split and order by utility and never stray: haptics alone say little, utility a lot
STRONG = Population("strong", "utility sets the side and the order", quadrant_weights={"utility": 1, "size": 1},
                    order_weights={"utility": 1}, rating_sd=0.5, adherence=(1.0, 1.0), cup=0.0)
STRONG_RUN = dict(scenes=6, objects=5, model="mln", comparisons="H:HU", simulations=4, n_jobs=1)


def _rows(result):
    return [{k: v for k, v in r.items()} for r in result["rows"]]


@pytest.fixture(scope="module")
def strong():
    return power_analysis(STRONG, [1, 2, 4], seed=0, **STRONG_RUN)


def test_rows_have_the_documented_fields(strong):
    assert [(r["participants"], r["comparison"]) for r in strong["rows"]] == [(1, "H:HU"), (2, "H:HU"), (4, "H:HU")]
    for r in strong["rows"]:
        assert {"participants", "comparison", "power", "mean_gain", "gain_ci95", "simulations"} <= set(r)
        assert r["simulations"] == 4 and 0 <= r["power"] <= 1 and r["power"] == r["detections"] / 4
        lo, hi = r["gain_ci95"]
        assert lo <= r["mean_gain"] <= hi
    assert strong["config"]["population"] == "strong" and strong["config"]["folds"] == 3
    assert strong["run"]["fits"] == 4 * 4 * 3 * 2  # simulations x largest count x folds x modality sets


def test_power_is_monotone_in_participants_for_a_strong_effect(strong):
    # Every assertion keeps a margin: this design's p-values are, per simulation, 0.010 0.022 0.91 0.51 at one
    # participant, 0.0024 0.0013 0.32 0.075 at two and 0.0064 0.0003 0.051 0.0037 at four, so "power 1.0 at
    # four" hung on 0.051 against alpha 0.05 (issue 29).  The median p falls about sevenfold per doubling.
    powers = [r["power"] for r in strong["rows"]]
    assert powers == sorted(powers) and powers[-1] >= 0.75 and powers[0] <= 0.5
    medians = [r["median_p"] for r in strong["rows"]]
    assert all(2 * later < earlier for earlier, later in zip(medians, medians[1:]))
    assert all(r["mean_gain"] > 0.05 for r in strong["rows"])


@pytest.mark.slow  # 18-25 s: two more power analyses (load 12-15 on 2 cores)
def test_power_is_reproducible_for_a_seed(strong):
    again = power_analysis(STRONG, [1, 2, 4], seed=0, **STRONG_RUN)
    assert _rows(again) == _rows(strong)
    other = power_analysis(STRONG, [2], seed=1, **STRONG_RUN)
    assert other["rows"][0]["mean_gain"] != strong["rows"][1]["mean_gain"]


def test_a_smaller_design_is_the_first_people_of_a_larger_one():
    small = simulate_study(2, 4, 5, seed=7)
    large = simulate_study(5, 4, 5, seed=7)
    assert [dumps_scene(s) for s in small] == [dumps_scene(s) for s in large[:8]]


def test_write_power_writes_json_and_plot(strong, tmp_path):
    paths = write_power(strong, tmp_path / "out")
    assert [p.name for p in paths] == ["power.json", "power.png"]
    assert json.loads(paths[0].read_text())["rows"] == strong["rows"]
    assert paths[1].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("kwargs, match", [
    ({"comparisons": "V-HV"}, "comparison 'V-HV': expected MODALITIES:MODALITIES"),
    ({"comparisons": "V:V"}, "compares V with itself"),
    ({"comparisons": "V:HX"}, "'X' is not a modality"),
    ({"alpha": 1.0}, "alpha 1.0"),
    ({"participants": [0, 3]}, "each at least 1"),
    ({"simulations": 0}, "simulations 0"),
    ({"population": "martians"}, "population 'martians'"),
])
def test_bad_designs_fail_before_anything_runs(kwargs, match):
    args = dict(population="study", participants=[2], comparisons="V:HV", simulations=1, **SMALL)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        power_analysis(**args)


def test_parse_comparisons_normalises():
    assert parse_comparisons("v:hv, HV:UVH") == [("V", "HV"), ("HV", "HUV")]


@pytest.mark.slow  # 20-39 s: a local dask cluster's start and a power analysis on it (load 12-15)
def test_dask_backend_gives_the_local_answer():
    distributed = pytest.importorskip("distributed")
    kw = dict(STRONG_RUN, simulations=2)
    local = power_analysis(STRONG, [1, 2], seed=5, **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, protocol="tcp") as c:
        remote = power_analysis(STRONG, [1, 2], seed=5, backend="dask", scheduler=c.scheduler_address, **kw)
    assert remote["rows"] == local["rows"] and remote["run"]["backend"] == "dask"


def test_power_does_not_hang_on_the_fit_s_last_digits(monkeypatch):
    # the MLN stops learning at a gradient of 1e-6, so weights the data makes equal come out a few 1e-6 apart,
    # differently on each platform: moving every weight by that much must not change a single detection
    import numpy as np

    from deskorg.models.mln import MLNOrganizer

    run = dict(STRONG_RUN, simulations=2)
    base = power_analysis(STRONG, [2], seed=0, **run)
    fit = MLNOrganizer.fit
    rng = np.random.default_rng(0)

    def nudged(self, *args, **kw):
        fit(self, *args, **kw)
        self.weights_ = self.weights_ + rng.normal(0.0, 3e-6, self.weights_.shape)
        return self

    monkeypatch.setattr(MLNOrganizer, "fit", nudged)
    assert _rows(power_analysis(STRONG, [2], seed=0, **run)) == _rows(base)
