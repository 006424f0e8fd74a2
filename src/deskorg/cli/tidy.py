"""``deskorg tidy`` (TidyBot-style scenarios) and ``deskorg place`` (named places on a desk): where things go."""

from __future__ import annotations

import json
from contextlib import contextmanager

import click

from ..semantic.registry import DEFAULT_PLACE_LEARNER, PLACE_LEARNERS
from . import main
from ._common import friendly_errors, info, progress, quiet_option, refuse_input_as_output


def _check_output(output: str, inputs: tuple[str, ...]) -> None:
    """Refuse an output that would replace an input (:func:`refuse_input_as_output`), or that lies in a
    folder that does not exist (the folders are not made: a typo would otherwise scatter files), before
    any work."""
    from pathlib import Path

    from ..core.files import check_output_file
    from ..errors import InputError

    refuse_input_as_output([("-o", output)], *inputs)
    if output == "-":
        return
    check_output_file(output)
    parent = Path(output).absolute().parent
    if not parent.is_dir():
        raise InputError(f"-o {output}: the folder {parent} does not exist (make it first; nothing was written)")


#: the variables a BLAS library reads for its thread count when it loads
_BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


@contextmanager
def _one_blas_thread():
    """One BLAS thread while placing (on a busy machine the default threading made it 2-3 times slower, and
    the benchmark measures it so); ``DESKORG_THREADS`` asks for more.

    threadpoolctl limits only the BLAS libraries already loaded; one first loaded inside (scipy's own
    OpenBLAS, when ``--method forest`` imports scikit-learn) would start on every core, so the variables it
    reads as it loads say the same while inside (restored after; a library loaded inside keeps the limit).
    """
    import os

    n = os.environ.get("DESKORG_THREADS", "1")
    n = int(n) if n.isascii() and n.isdigit() and int(n) > 0 else 1
    saved = {k: os.environ.get(k) for k in _BLAS_THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(_BLAS_THREAD_VARIABLES, str(n)))
    try:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:  # threadpoolctl comes with scikit-learn; without it, the variables alone
            yield
            return
        with threadpool_limits(limits=n, user_api="blas"):
            yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", default="-", show_default=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Where to write the predictions (JSON; '-' for standard output).")
@click.option("--method", default=DEFAULT_PLACE_LEARNER, show_default=True, type=click.Choice(list(PLACE_LEARNERS)),
              help="The place learner (deskorg.semantic.registry; docs/semantic.md).")
@click.option("--balanced", is_flag=True, help="Assume the objects spread over the receptacles like the examples "
              "do, and assign them jointly (off by default; docs/semantic.md).")
@click.option("--alone", is_flag=True, help="Place each object without the names of the scenario's other objects "
              "to place (as if each came alone).")
@click.option("--weights-from-examples", "own_weights", is_flag=True,
              help="explained, combined: choose the embedding members' weights by leave-one-out on FILE's seen "
                   "placements instead of using the ones chosen so on the TidyBot benchmark's (docs/semantic.md).")
@click.option("--rules/--no-rules", "show_rules", default=False,
              help="Print each scenario's explanation and rule per receptacle.")
@quiet_option
@friendly_errors
def tidy(file, output, method, balanced, alone, own_weights, show_rules) -> None:
    """Place every unseen object of the scenarios in FILE (YAML, the TidyBot schema) and write the predictions.

    Each scenario is one person's examples: `receptacles`, `seen_placements` ([object, receptacle]
    pairs) and `unseen_objects`, or `unseen_placements` to score against. The output holds, per scenario,
    the explanation the examples support ("sorts by colour"), each object's receptacle and confidence and
    each receptacle's rule, and `accuracy`, `correct`, `total` where answers were given
    (docs/semantic.md). `annotator_notes` is never read.

    \b
    deskorg tidy scenarios.yml -o predictions.json
    """
    from ..core.files import atomic_write_text
    from ..semantic.tidybot import read_scenarios
    from ..semantic.tidybot import tidy as run_tidy

    _check_output(output, (file,))
    scenarios = read_scenarios(file)
    with _one_blas_thread():
        result = run_tidy(scenarios, method=method, balanced=balanced, alone=alone,
                          weights="examples" if own_weights else None,
                          progress=(lambda items: progress(items, "placing", total=len(scenarios)))
                          if len(scenarios) > 1 else None)
    text = json.dumps(result, indent=1, ensure_ascii=False) + "\n"
    if output == "-":
        click.echo(text, nl=False)
    else:
        atomic_write_text(output, text)
    if show_rules:
        for s in result["scenarios"]:
            rules = "; ".join(f"{place}: {words}" for place, words in s["rules"].items())
            said = f" {s['explanation']}:" if s.get("explanation") else ""
            info(f"scenario {s['scenario']}:{said} {rules}")
    where = "standard output" if output == "-" else output
    if result["accuracy"] is not None:
        info(f"{method}: {result['correct']}/{result['total']} = {result['accuracy']:.1%} correct -> {where}")
    else:
        info(f"{method}: {sum(len(s['predictions']) for s in result['scenarios'])} objects placed -> {where}")


@main.command()
@click.argument("train", type=click.Path(dir_okay=False, allow_dash=True))
@click.argument("objects", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--person", default=None, help="Learn from this person's TRAIN scenes only.")
@click.option("-o", "--output", default="-", show_default=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Where to write the organized scenes ('-' for stdout).")
@friendly_errors
def place(train, objects, person, output) -> None:
    """Put every object of the scenes in OBJECTS in one of their named places, learned from TRAIN.

    TRAIN holds a person's organized scenes whose objects are in named places (each object's `place`,
    or the scene's `places` with footprints that hold them); each scene of OBJECTS names its places.
    Every object gets the place where objects like it went (by its name, so new objects work too) and a
    position inside it: spread over a region, at a container's centre, none off the desk (docs/semantic.md).

    \b
    deskorg place my-desks.jsonl new-desk.jsonl -o organized.jsonl
    """
    from ..core.scenefile import read_scenes, write_scenes
    from ..errors import InputError
    from ..semantic.desk import DeskPlacer, place_scenes

    _check_output(output, (train, objects))
    scenes = read_scenes(train)
    if person is not None:
        scenes = [s for s in scenes if s.person == person]
        if not scenes:
            raise InputError(f"--person {person!r}: no scenes of that person in {train}")
    new = read_scenes(objects)
    with _one_blas_thread():
        # the learner's refusals speak of scenes; the user needs the file they came from
        try:
            placer = DeskPlacer().fit(scenes)
        except InputError as e:
            raise InputError(f"{train}: {e}") from None
        try:
            out = place_scenes(scenes, new, placer=placer)
        except InputError as e:
            raise InputError(f"{objects}: {e}") from None
        explanation, rules = placer.explanation(), placer.describe()
    write_scenes(out, output)
    info(f"the examples: {explanation}; the places, as the examples describe them (the rules applied): " +
         "; ".join(f"{p}: {words}" for p, words in rules.items()))
    for s in out:
        where = ", ".join(f"{o.label} -> {o.place}" for o in s.objects)
        info(f"scene {s.scene}: {where}")
