"""Progress of long work: a callback in the Python API (with the time left), -q on the command line."""

from __future__ import annotations

from click.testing import CliRunner

from deskorg.cli import main
from deskorg.datasets.simulate import simulate_study
from deskorg.experiments.power import power_analysis
from deskorg.experiments.progress import ProgressUpdate, as_wrapper, duration
from deskorg.experiments.run import run_experiment


def test_run_experiment_calls_a_callback_after_every_job():
    scenes = simulate_study(participants=2, scenes=6, objects=4, seed=0)
    seen: list[ProgressUpdate] = []
    run_experiment(scenes, "tailored", ["random"], modalities=["V"], folds=2, seed=0, n_jobs=1, progress=seen.append)
    assert seen[0].done == 0 and seen[0].remaining is None
    assert [u.done for u in seen] == list(range(seen[0].total + 1))  # 2 people x 2 folds
    assert seen[-1].total == 4 and seen[-1].fraction == 1.0
    assert all(u.remaining is not None and u.remaining >= 0 for u in seen[1:])
    assert "4/4 (100%)" in seen[-1].line()


def test_power_analysis_reports_the_simulations_first():
    stages = []
    power_analysis("study", [2], scenes=4, objects=4, model="random", comparisons="V:HV", simulations=2,
                   folds=2, n_jobs=1, progress=lambda u: stages.append((u.stage, u.done, u.total)))
    assert stages[0] == ("simulating studies", 0, 2)
    assert ("simulating studies", 2, 2) in stages
    assert stages[-1][1] == stages[-1][2] and stages[-1][0].startswith("evaluating")


def test_an_iterator_wrapper_still_works_and_none_is_silent():
    calls = []

    def wrapper(items, description, total=None):
        calls.append((description, total))
        yield from items

    assert list(as_wrapper(wrapper)(range(3), "x", total=3)) == [0, 1, 2] and calls == [("x", 3)]
    assert list(as_wrapper(None)(range(2), "x")) == [0, 1]


def test_time_left_reads_as_a_person_reads_it():
    assert duration(42) == "42 s" and duration(185) == "3 min 5 s" and duration(3720) == "1 h 02 min"
    u = ProgressUpdate("evaluating", 10, 40, 20.0)
    assert u.remaining == 60.0 and u.line() == "evaluating: 10/40 (25%), 20 s, about 1 min 0 s left"


def test_quiet_silences_status_lines_but_not_errors(tmp_path):
    loud = CliRunner().invoke(main, ["simulate", "study", "--participants", "1", "--scenes", "2", "-o",
                                     str(tmp_path / "a.jsonl")])
    assert loud.exit_code == 0 and "wrote" in loud.output
    quiet = CliRunner().invoke(main, ["-q", "simulate", "study", "--participants", "1", "--scenes", "2", "-o",
                                      str(tmp_path / "b.jsonl")])
    assert quiet.exit_code == 0 and quiet.output == ""
    again = CliRunner().invoke(main, ["simulate", "study", "--participants", "1", "--scenes", "2", "-o",
                                      str(tmp_path / "c.jsonl")])
    assert "wrote" in again.output  # -q does not outlive its invocation
    r = CliRunner().invoke(main, ["power", "-q", "--participants", "3,x", "-o", str(tmp_path / "p")])
    assert r.exit_code == 2 and "--participants '3,x'" in r.output
