"""Reports: figures, report.md and a self-contained report.html."""

from __future__ import annotations

import math
import re

import pytest
from test_run_doubles import DOUBLES, FixedKOrganizer, MajorityOrganizer

import deskorg
from deskorg.experiments.report import figures, pct, report_markdown, write_report
from deskorg.experiments.run import run_experiment

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def results():
    scenes = deskorg.simulate_study(participants=3, scenes=8, objects=4, seed=3)
    return run_experiment(scenes, ["tailored", "generalized"], DOUBLES, modalities=("V", "HV", "HUV"), folds=2, seed=0,
                          n_jobs=1, source="three.jsonl")


@pytest.mark.slow
def test_write_report_writes_everything(results, tmp_path):
    paths = write_report(results, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == sorted(["results.json", "results.csv", "modalities-tailored.png", "people-tailored.png",
                            "modalities-generalized.png", "report.md", "report.html"])
    assert sorted(p.name for p in tmp_path.iterdir()) == names  # nothing else, no temp files
    for p in paths:
        if p.suffix == ".png":
            assert p.read_bytes().startswith(PNG) and p.stat().st_size > 5000


def test_markdown_links_the_figures_and_tabulates_conditions(results, tmp_path):
    write_report(results, tmp_path)
    md = (tmp_path / "report.md").read_text()
    for link in re.findall(r"!\[[^]]*\]\(([^)]+)\)", md):
        assert (tmp_path / link).is_file()
    assert "three.jsonl" in md
    agg = results.aggregate("tailored", "majority", "HUV")
    assert f"| majority | HUV | {pct(agg['accuracy'])} |" in md
    for t in results.tests:
        assert t["label"] in md
    assert "| person | majority | random |" in md and "| p03 |" in md


def test_html_is_self_contained_and_says_what_the_markdown_says(results, tmp_path):
    write_report(results, tmp_path)
    page = (tmp_path / "report.html").read_text()
    srcs = re.findall(r'src="([^"]+)"', page)
    assert len(srcs) == 3 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "<link" not in page and "http" not in page
    for t in results.tests:
        assert t["label"].replace(">", "&gt;") in page


def test_noise_report_and_skipped_fits(tmp_path):
    r = run_experiment(None, "noise", {"majority": MajorityOrganizer(), "fixedk": FixedKOrganizer()}, modalities=("HUV",),
                       folds=2, seed=0, n_jobs=1, noise_levels=(0.0, 0.15), noise_scenes=6)
    assert set(figures(r)) == {"noise.png"}
    write_report(r, tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert "![noise](noise.png)" in md
    assert "## Skipped fits" in md and "fixed K" in md
    assert "| 0.15 | majority | HUV |" in md


def test_undefined_figures_show_as_na():
    assert pct(math.nan) == "n/a" and pct(None) == "n/a" and pct(0.9234) == "92.3%"


@pytest.mark.slow
def test_report_markdown_is_deterministic(results):
    assert report_markdown(results).split("Run:")[0] == report_markdown(results).split("Run:")[0]


@pytest.mark.slow
def test_study_reference_only_for_forest_conditions_in_the_run(tmp_path):
    scenes = deskorg.simulate_study(participants=2, scenes=4, objects=4, seed=3)
    r = run_experiment(scenes, "tailored", ["forest", "random"], modalities=("HV",), folds=2, seed=0, n_jobs=1,
                       model_params={"forest": {"decode": "study", "n_estimators": 4}})
    md = report_markdown(r)
    assert "| HV | 92% |" in md and "| V | 83% |" not in md
    assert "study's random forest" not in report_markdown(run_experiment(
        scenes, "tailored", DOUBLES, modalities=("HV",), folds=2, seed=0, n_jobs=1))


def test_intervals_are_clipped_to_0_100_percent():
    import deskorg.experiments.report as report

    assert getattr(report, "_ci_text")([-0.12, 1.3]) == "[0.0, 100.0]"
    assert getattr(report, "_err")({"accuracy": 0.95, "ci95": [0.8, 1.1]}) == pytest.approx((0.15, 0.05))


def test_noise_figure_draws_the_random_baseline_once():
    from deskorg.experiments.report import noise_lines

    r = run_experiment(None, "noise", {"majority": MajorityOrganizer(), "random": MajorityOrganizer()},
                       modalities=("V", "HV", "HUV"), folds=2, seed=0, n_jobs=1, noise_levels=(0.0, 0.15), noise_scenes=6)
    assert sorted(noise_lines(r)) == [("majority", "HUV"), ("majority", "HV"), ("majority", "V"), ("random", "HUV")]
    assert all(len(v) == 2 for v in noise_lines(r).values())


def test_report_shows_both_scorings_and_says_which_the_figures_use(tmp_path):
    scenes = deskorg.simulate_study(participants=2, scenes=4, objects=4, seed=3)
    r = run_experiment(scenes, "tailored", ["forest", "random"], modalities=("HV",), folds=2, seed=0, n_jobs=1,
                       scoring="independent")
    md = report_markdown(r)
    assert "| model | modalities | decoded | 95% CI | independent | 95% CI |" in md
    assert "use the independent scoring" in md and "Welch's t-tests (independent scoring)" in md
    agg = r.aggregate("tailored", "forest", "HV")
    assert f"| forest | HV | {pct(agg['accuracy'])} |" in md and pct(agg["independent_accuracy"]) in md
    assert "| modalities | study | this run, independent | this run, decoded |" in md
