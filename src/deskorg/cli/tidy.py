"""``deskorg tidy`` (TidyBot-style scenarios) and ``deskorg place`` (named places on a desk): where things go."""

from __future__ import annotations

import json

import click

from . import main
from ._common import friendly_errors, info


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Where to write the predictions (JSON).")
@click.option("--method", default="combined", show_default=True,
              type=click.Choice(["combined", "transductive", "prototype", "nearest", "forest", "rule"]),
              help="The place learner (docs/semantic.md).")
@click.option("--balanced", is_flag=True, help="Assume the objects spread over the receptacles like the examples "
              "do, and assign them jointly (off by default; docs/semantic.md).")
@click.option("--weights-from-examples", "own_weights", is_flag=True,
              help="combined: choose the members' weights by leave-one-out on FILE's seen placements instead of "
                   "using the ones chosen so on the TidyBot benchmark's (docs/semantic.md).")
@click.option("--rules/--no-rules", "show_rules", default=False, help="Print each scenario's rule per receptacle.")
@friendly_errors
def tidy(file, output, method, balanced, own_weights, show_rules) -> None:
    """Place every unseen object of the scenarios in FILE (YAML, the TidyBot schema) and write the predictions.

    Each scenario is one person's examples: `receptacles`, `seen_placements` ([object, receptacle]
    pairs) and `unseen_objects`, or `unseen_placements` to score against. The output holds, per scenario,
    each object's receptacle and confidence and the rule induced per receptacle, and `accuracy`,
    `correct`, `total` where answers were given (docs/semantic.md). `annotator_notes` is never read.

    \b
    deskorg tidy scenarios.yml -o predictions.json --method combined
    """
    from ..core.files import atomic_write_text, check_output_file
    from ..semantic.tidybot import read_scenarios
    from ..semantic.tidybot import tidy as run_tidy

    check_output_file(output)
    scenarios = read_scenarios(file)
    result = run_tidy(scenarios, method=method, balanced=balanced, weights="examples" if own_weights else None)
    atomic_write_text(output, json.dumps(result, indent=1, ensure_ascii=False) + "\n")
    if show_rules:
        for s in result["scenarios"]:
            rules = "; ".join(f"{place}: {words}" for place, words in s["rules"].items())
            click.echo(f"scenario {s['scenario']}: {rules}")
    if result["accuracy"] is not None:
        info(f"{method}: {result['correct']}/{result['total']} = {result['accuracy']:.1%} correct -> {output}")
    else:
        info(f"{method}: {sum(len(s['predictions']) for s in result['scenarios'])} objects placed -> {output}")


@main.command()
@click.argument("train", type=click.Path(dir_okay=False, allow_dash=True))
@click.argument("objects", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--person", default=None, help="Learn from this person's TRAIN scenes only.")
@click.option("-o", "--output", default="-", show_default=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Where to write the organised scenes ('-' for stdout).")
@friendly_errors
def place(train, objects, person, output) -> None:
    """Put every object of the scenes in OBJECTS in one of their named places, learned from TRAIN.

    TRAIN holds a person's organised scenes whose objects are in named places (each object's `place`,
    or the scene's `places` with footprints that hold them); each scene of OBJECTS names its places.
    Every object gets the place where objects like it went (by its name, so new objects work too) and a
    position inside it: spread over a region, at a container's centre, none off the desk (docs/semantic.md).

    \b
    deskorg place my-desks.jsonl new-desk.jsonl -o organised.jsonl
    """
    from ..core.scenefile import read_scenes, write_scenes
    from ..errors import InputError
    from ..semantic.desk import DeskPlacer, place_scenes

    scenes = read_scenes(train)
    if person is not None:
        scenes = [s for s in scenes if s.person == person]
        if not scenes:
            raise InputError(f"--person {person!r}: no scenes of that person in {train}")
    placer = DeskPlacer().fit(scenes)
    out = place_scenes(scenes, read_scenes(objects), placer=placer)
    write_scenes(out, output)
    info("the places, as the examples describe them: " +
         "; ".join(f"{p}: {words}" for p, words in placer.describe().items()))
    for s in out:
        where = ", ".join(f"{o.label} -> {o.place}" for o in s.objects)
        info(f"scene {s.scene}: {where}")
