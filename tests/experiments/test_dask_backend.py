"""The Dask backend: a local scheduler and two workers on loopback give the local run's results."""

from __future__ import annotations

import json

import pytest

distributed = pytest.importorskip("distributed")
import cloudpickle  # noqa: E402  (a dependency of distributed)
import test_run_doubles  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from test_run_doubles import DOUBLES  # noqa: E402

import deskorg  # noqa: E402
from deskorg.cli import main  # noqa: E402
from deskorg.core.scenefile import write_scenes  # noqa: E402
from deskorg.experiments.run import run_experiment  # noqa: E402

pytestmark = pytest.mark.slow  # whole-system tests: `pytest -m "not slow"` leaves them out

# The workers cannot import the tests directory: ship the doubles' code with the tasks.
cloudpickle.register_pickle_by_value(test_run_doubles)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, protocol="tcp") as c:
        assert c.scheduler_address.startswith("tcp://127.0.0.1:")
        yield c


def _compared(r):
    d = json.loads(r.to_json())
    run = d.pop("run")
    return d, run


def test_dask_equals_local(cluster):
    scenes = deskorg.simulate_study(participants=3, scenes=8, objects=4, seed=9)
    kw = dict(protocol=["tailored", "lopo"], models=DOUBLES, modalities=("V", "HUV"), folds=2, seed=3)
    local, _ = _compared(run_experiment(scenes, n_jobs=1, **kw))
    remote, run = _compared(run_experiment(scenes, backend="dask", scheduler=cluster.scheduler_address, **kw))
    assert remote == local
    assert run["backend"] == "dask" and run["scheduler"] == cluster.scheduler_address
    assert len(run["timings"]) == len(remote["folds"])
    with distributed.Client(cluster.scheduler_address) as client:
        assert len(client.scheduler_info()["workers"]) == 2


def test_cli_dask_backend(cluster, tmp_path):
    data = tmp_path / "d.jsonl"
    write_scenes(deskorg.simulate_study(participants=2, scenes=4, objects=4, seed=1), data)
    outs = {}
    for name, extra in (("local", ["--jobs", "1"]), ("dask", ["--backend", "dask", "--scheduler",
                                                              cluster.scheduler_address])):
        r = CliRunner().invoke(main, ["evaluate", str(data), "--models", "random", "--modalities", "V",
                                      "--folds", "2", "-o", str(tmp_path / name), *extra], catch_exceptions=False)
        assert r.exit_code == 0, r.output
        outs[name] = json.loads((tmp_path / name / "results.json").read_text())
        outs[name].pop("run")
    assert outs["local"] == outs["dask"]
