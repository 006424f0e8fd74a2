"""Start-up cost of the command line, as whole processes, against the imports it cannot avoid.

Targets (issue 11), medians of several runs measured in this run:

* ``deskorg --help``  <=  2x  ``python -c "import numpy"``
* ``deskorg organize --model M one.jsonl`` (one 7-object scene, forest)  <=  2x
  ``python -c "import numpy, scipy.optimize"``

Also reports whether a loaded forest organised without importing scikit-learn.
Run: ``python benchmarks/run.py startup`` (``REPEAT=9`` for more runs; ``--quick``: 3 runs).  A missed
target prints ``MISSED:`` and exits 1.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402

REPEAT = int(os.environ.get("REPEAT", "7"))


def _deskorg() -> list[str]:
    script = Path(sys.executable).with_name("deskorg")
    return [str(script)] if script.exists() else [sys.executable, "-m", "deskorg"]


def _median_seconds(cmd: list[str]) -> float:
    times = []
    subprocess.run(cmd, check=True, capture_output=True)  # warm the file cache once
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _fixtures(tmp: Path) -> tuple[Path, Path]:
    from deskorg.core.scenefile import write_scenes
    from deskorg.datasets.study import load_study
    from deskorg.models.persistence import save_model
    from deskorg.models.registry import make_model

    scenes = load_study()
    person = scenes[0].person
    mine = [s for s in scenes if s.person == person]
    model, one = tmp / "forest.model", tmp / "one.jsonl"
    save_model(make_model("forest").fit(mine), model)
    write_scenes([mine[0].unplaced()], one)
    assert mine[0].k == 7
    return model, one


def main(argv: list[str]) -> int:
    global REPEAT
    if quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]), "3 runs per command").parse_args(
            argv).quick:
        REPEAT = 3
    targets = Targets()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        model, one = _fixtures(tmp)
        cli = _deskorg()
        organize = [*cli, "organize", "--model-file", str(model), str(one), "-o", str(tmp / "out.jsonl")]
        numpy = _median_seconds([sys.executable, "-c", "import numpy"])
        help_ = _median_seconds([*cli, "--help"])
        scipy = _median_seconds([sys.executable, "-c", "import numpy, scipy.optimize"])
        org = _median_seconds(organize)
        probe = ("import runpy, sys; sys.argv = ['deskorg', 'organize', '--model', %r, %r, '-o', %r]\n"
                 "try:\n    runpy.run_module('deskorg', run_name='__main__')\n"
                 "except SystemExit:\n    pass\n"
                 "print('sklearn' in sys.modules, 'matplotlib' in sys.modules)"
                 % (str(model), str(one), str(tmp / "out2.jsonl")))
        loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    sk, mpl = loaded.stdout.split()[-2:]
    print(f"runs per command: {REPEAT} (median); command line: {' '.join(cli)}")
    print(f"python -c 'import numpy'                  {numpy * 1000:7.0f} ms")
    print(f"deskorg --help                            {help_ * 1000:7.0f} ms   ratio {help_ / numpy:4.2f}x  "
          "(target <= 2x)")
    targets.check("deskorg --help <= 2x import numpy", help_ <= 2 * numpy, f"{help_ / numpy:.2f}x")
    print(f"python -c 'import numpy, scipy.optimize'  {scipy * 1000:7.0f} ms")
    print(f"deskorg organize (7 objects, forest)      {org * 1000:7.0f} ms   ratio {org / scipy:4.2f}x  "
          "(target <= 2x)")
    targets.check("deskorg organize <= 2x import numpy, scipy.optimize", org <= 2 * scipy, f"{org / scipy:.2f}x")
    print(f"organize imported scikit-learn: {sk}; matplotlib: {mpl}")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
