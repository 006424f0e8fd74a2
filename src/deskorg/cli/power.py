"""``deskorg power``: how many participants a study needs to detect a modality's gain."""

from __future__ import annotations

from pathlib import Path

import click

from ..core.files import atomic_dir, check_output_dir
from ..core.reading import listed
from ..core.scenefile import MAX_OBJECTS
from ..datasets.simulate import POPULATIONS
from ..errors import InputError
from ..experiments.power import POWER_FOLDS, power_analysis, write_power
from ..models.registry import MODELS
from . import main
from ._common import (
    friendly_errors,
    info,
    model_params,
    output_dir,
    plain_numbers,
    plural,
    progress,
    quiet_option,
    refuse_empty,
    seed_option,
)


def _counts(spec: str) -> list[int]:
    out = list(plain_numbers(spec, f"--participants {spec!r}: expected comma-separated counts, e.g. 3,6,11,20",
                             kind=int))
    if not out:
        raise InputError("--participants: expected at least one count")
    from collections import Counter

    repeated = sorted(n for n, c in Counter(out).items() if c > 1)
    if repeated:  # 1,1,1 is a typo for a list of designs, not three designs
        raise InputError(f"--participants {spec!r}: {listed(repeated)} given more than once, expected "
                         "distinct counts, e.g. 3,6,11,20")
    if min(out) < 1 or max(out) > MAX_PARTICIPANTS:
        raise InputError(f"--participants {spec!r}: expected counts from 1 to {MAX_PARTICIPANTS:,}")
    return out


#: the most participants one simulated study may have
MAX_PARTICIPANTS = 10_000


@main.command()
@click.option("--population", default="study", show_default=True, type=click.Choice(list(POPULATIONS)),
              help="Simulated population (docs/simulate.md).")
@click.option("--participants", default="3,6,11,20", show_default=True,
              help="Comma-separated participant counts to evaluate, one simulated study design each.")
@click.option("--scenes", default=30, show_default=True, type=click.IntRange(2, 100_000),
              help="Scenes per participant.")
@click.option("--objects", default=7, show_default=True, type=click.IntRange(1, MAX_OBJECTS),
              help="Objects per scene.")
@click.option("--model", default="forest", show_default=True, help="Model name (deskorg evaluate's names).")
@click.option("--param", "params", multiple=True, metavar="[MODEL.]NAME=VALUE",
              help="A hyper-parameter of the model, e.g. forest.n_estimators=10; NAME=VALUE where one model runs, "
                   "as here (repeatable; docs/model-format.md lists them).")
@click.option("--compare", default="V:HV,HV:HUV", show_default=True,
              help="Comma-separated comparisons A:B of modality sets (the gain is B minus A).")
@click.option("--simulations", default=20, show_default=True, type=click.IntRange(1, 10_000),
              help="Simulated studies per participant count.")
@click.option("--alpha", default=0.05, show_default=True, type=click.FloatRange(0, 1, min_open=True, max_open=True),
              help="Significance level of each Welch test.")
@click.option("--folds", default=POWER_FOLDS, show_default=True, type=click.IntRange(2),
              help="Folds of the tailored protocol in each simulated study.")
@seed_option
@click.option("-o", "--output", "outdir", callback=refuse_empty, default=None, type=click.Path(file_okay=False),
              help="Directory for power.json and power.png (required from 0.3.0; now: power).")
@click.option("--jobs", default=-1, show_default=True, type=int, help="Local worker processes (-1: every core).")
@click.option("--backend", type=click.Choice(["local", "dask"]), default="local", show_default=True,
              help="local: joblib on this machine; dask: a Dask distributed cluster (needs --scheduler).")
@click.option("--scheduler", metavar="tcp://HOST:PORT", help="The Dask scheduler's address.")
@quiet_option
@friendly_errors
def power(population, participants, scenes, objects, model, params, compare, simulations, alpha, folds, seed,
          outdir, jobs, backend, scheduler) -> None:
    """Power of a study design: simulate it many times, test each comparison, count detections.

    Each simulated study (seeded per simulation) runs the tailored protocol and Welch's t-test;
    the power is the share of studies whose gain is positive with p < alpha. Writes power.json
    (one row per participants x comparison) and power.png. Simulated data shows what the
    population assumes, not evidence about real people (docs/simulate.md).

    \b
    deskorg power --population study --participants 3,6,11 --compare V:HV,HV:HUV \\
        --simulations 10 --seed 0 -o power/
    """
    outdir = output_dir("-o", outdir, "power")
    if backend == "dask" and not scheduler:
        raise InputError("--backend dask needs --scheduler tcp://HOST:PORT")
    counts = _counts(participants)
    if model not in MODELS:  # before the "simulating" line and any work
        raise InputError(f"--model {model!r} is not known; expected one of {', '.join(MODELS)}")
    try:  # refused before the simulations: an empty name, or a folder of files deskorg did not write
        check_output_dir(outdir)
    except OSError as e:
        raise InputError(f"-o {outdir!r}: {e.strerror}") from None
    info(f"simulating {plural(simulations, 'study')} of up to {plural(max(counts), population + ' participant')} x {plural(scenes, 'scene')} x "
         f"{plural(objects, 'object')} (seed {seed}); {model}, {folds}-fold tailored, comparisons {compare}")
    result = power_analysis(population, counts, scenes=scenes, objects=objects, model=model, comparisons=compare,
                            simulations=simulations, alpha=alpha, seed=seed, folds=folds, n_jobs=jobs,
                            backend=backend, scheduler=scheduler, model_params=model_params(params, [model]).get(model),
                            progress=progress)
    with atomic_dir(outdir) as tmp:  # power.json and power.png land together, replacing an earlier run's
        write_power(result, tmp)
    for r in result["rows"]:
        ci = r["gain_ci95"]
        ci_text = f" [{ci[0]:+.1%}, {ci[1]:+.1%}]" if ci else ""
        info(f"  {r['participants']:>3} participants  {r['comparison']:<8} power {r['power']:.2f}  "
             f"mean gain {r['mean_gain']:+.1%}{ci_text}")
    info(f"{plural(result['run']['fits'], 'fit')} in {result['run']['seconds']:.1f} s; wrote power.json and power.png "
         f"-> {Path(outdir)}/")
