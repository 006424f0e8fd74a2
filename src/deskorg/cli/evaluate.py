"""``deskorg evaluate``: run the study's protocols and write results, figures and a report."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import click

from ..core.annotation import check_relations
from ..core.files import atomic_dir, check_output_dir
from ..core.scenefile import SceneFileError, read_scenes
from ..datasets.study import load_study, study_path
from ..errors import InputError
from ..experiments.report import pct, write_report
from ..experiments.run import (
    NOISE_LEVELS,
    PROTOCOLS,
    QUICK,
    SCORINGS,
    annotate_placed,
    parse_protocols,
    run_experiment,
)
from . import main
from ._common import (
    friendly_errors,
    info,
    jobs_option,
    model_params,
    output_dir,
    plain_numbers,
    plural,
    progress,
    quiet_option,
    refuse_empty,
    refuse_input_as_output,
    seed_option,
)


def _floats(spec: str) -> tuple[float, ...]:
    out = plain_numbers(spec, f"--noise-levels {spec!r}: expected comma-separated probabilities, e.g. 0,0.05,0.15")
    if not out:
        raise InputError("--noise-levels: expected at least one probability")
    return out


def _people(spec: str | None):
    if spec is None:
        return None
    spec = spec.strip()
    if spec.isascii() and spec.isdigit():  # a count; '\u00b2'.isdigit() too, and int() refuses it
        return int(spec)
    return [p.strip() for p in spec.split(",") if p.strip()]


@main.command()
@click.argument("data", required=False, type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--protocol", default="tailored", show_default=True,
              help=f"{'|'.join(PROTOCOLS)}, or several comma-separated.")
@click.option("--models", "--model", "models", default="forest,random", show_default=True,
              help="Comma-separated model names (--model is the same option).")
@click.option("--modalities", default="all", show_default=True,
              help="'all' (H,U,V,HU,HV,UV,HUV) or a comma-separated list such as V,HV,HUV; S (the object's "
                   "name embedding, forests only) combines too: S,SV,SHUV.")
@click.option("--folds", default=5, show_default=True, type=click.IntRange(2), help="k of the k-fold splits.")
@seed_option
@click.option("-o", "--output", "outdir", callback=refuse_empty, default=None, type=click.Path(file_okay=False),
              help="Directory for results, figures and the report (required from 0.3.0; now: results).")
@click.option("--json", "as_json", is_flag=True, help="Also print the aggregates as JSON on stdout.")
@jobs_option
@click.option("--backend", type=click.Choice(["local", "dask"]), default="local", show_default=True,
              help="local: joblib on this machine; dask: a Dask distributed cluster (needs --scheduler).")
@click.option("--scheduler", metavar="tcp://HOST:PORT", help="The Dask scheduler's address.")
@click.option("--noise-levels", default=",".join(f"{p:g}" for p in NOISE_LEVELS), show_default=True,
              help="Stochasticities for the noise protocol.")
@click.option("--noise-scenes", default=30, show_default=True, type=click.IntRange(2),
              help="Synthetic scenes per noise level (noise protocol without DATA).")
@click.option("--people", help="Only these people (comma-separated), or the first N.")
@click.option("--compare", "compare", multiple=True, metavar="MODEL:MODS,MODEL:MODS",
              help="A Welch test to run instead of the defaults, e.g. forest:V,forest:HV (repeatable).")
@click.option("--param", "params", multiple=True, metavar="[MODEL.]NAME=VALUE",
              help="A model hyper-parameter for the whole grid, e.g. forest.decode=study; NAME=VALUE where one "
                   "model runs (repeatable; docs/model-format.md lists them).")
@click.option("--scoring", type=click.Choice(list(SCORINGS)), default="decoded", show_default=True,
              help="Which accuracy the figures and t-tests use: the decoded desk (what a user gets) or each "
                   "classifier's argmax on its own (the study's scoring). Both are always in the results.")
@click.option("--quick", is_flag=True,
              help=f"A small grid: modalities {','.join(QUICK['modalities'])}, {QUICK['folds']} folds, "
                   f"the first {QUICK['people']} people.")
@click.option("--recompute-relations", is_flag=True,
              help="Recompute relations that contradict the positions instead of stopping with an error.")
@quiet_option
@friendly_errors
def evaluate(data, protocol, models, modalities, folds, seed, outdir, as_json, jobs, backend, scheduler,
             noise_levels, noise_scenes, people, compare, params, scoring, quick, recompute_relations=False) -> None:
    """Evaluate models on DATA (scenes with relations, or placed scenes) under the study's protocols.

    Writes results.json, results.csv, figures, report.md and report.html to the output directory
    (docs/results.md). Without DATA the noise protocol simulates the study's synthetic data at each
    noise level, and the other protocols use the bundled study data set. Placed scenes without
    relations are annotated from their positions first, as `deskorg train` does.
    """
    outdir = output_dir("-o", outdir, "results")
    refuse_input_as_output([("-o", outdir)], data)
    check_output_dir(outdir)  # before the experiment: a refused -o must not cost the run
    protocols = parse_protocols(protocol)
    if backend == "dask" and not scheduler:
        raise InputError("--backend dask needs --scheduler tcp://HOST:PORT")
    if data is not None:
        scenes, annotated = annotate_placed(read_scenes(data))
        if annotated:
            info(f"annotated {annotated} placed scene{'s' if annotated != 1 else ''} without relations "
                 "from their positions")
        scenes, n_fixed = check_relations(scenes, data, recompute=recompute_relations)
        source = data
        if n_fixed:
            info(f"recomputed {n_fixed} relation labels that contradicted the positions")
    elif protocols == ("noise",):
        scenes, source = None, None
    else:
        scenes, source = load_study(), str(study_path())
        info(f"no DATA given: using the bundled study data ({plural(len(scenes), 'scene')})")
    comparisons = None
    if compare:
        comparisons = []
        for c in compare:
            parts = [p for p in c.split(",") if p.strip()]
            if len(parts) != 2:
                raise InputError(f"--compare {c!r}: expected two conditions, e.g. forest:V,forest:HV")
            comparisons.append(tuple(parts))
    grid = dict(modalities=modalities, folds=folds, people=_people(people))
    if quick:
        grid.update(QUICK)
    params = model_params(params, [m for m in models.split(",") if m.strip()])
    levels = _floats(noise_levels)
    try:
        results = run_experiment(scenes, protocols, models, seed=seed, n_jobs=jobs, progress=progress,
                                 backend=backend, scheduler=scheduler, noise_levels=levels,
                                 noise_scenes=noise_scenes, comparisons=comparisons, model_params=params,
                                 source=source, scoring=scoring, **grid)
    except SceneFileError:
        raise  # its problems name the file already
    except InputError as e:
        if data is None or str(e).startswith(f"{data}:"):
            raise
        raise InputError(f"{data}: {e}") from None  # e.g. scenes without relations: say which file
    with atomic_dir(outdir) as tmp:  # the whole report lands at once; a rerun never mixes two runs' figures
        write_report(results, tmp)
    if results.skipped:
        count = Counter((s["model"], s["protocol"]) for s in results.skipped)
        first = {(s["model"], s["protocol"]): s["error"] for s in reversed(results.skipped)}
        for (model, proto), n in count.items():
            info(f"[yellow]skipped[/] {plural(n, model + ' fit')} ({proto}; see results.json), e.g. {first[(model, proto)]}")
    for a in results.aggregates:
        if a["person"] is None and a["modalities"] == results.config["modalities"][-1]:
            noise = "" if a["noise"] is None else f" p={a['noise']:g}"
            info(f"{a['protocol']}{noise} {a['model']} {a['modalities']}: decoded {pct(a['accuracy'])}, "
                 f"independent {pct(a['independent_accuracy'])}")
    info(f"{plural(results.run['fits'], 'fit')} in {results.run['seconds']:.1f} s; wrote results.json, results.csv, "
         f"report.md, report.html and figures -> {Path(outdir)}/")
    if as_json:
        click.echo(json.dumps(json.loads(results.to_json())["aggregates"], indent=1))
