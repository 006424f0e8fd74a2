"""``deskorg tidy``: place the unseen objects of TidyBot-style scenarios from each person's examples."""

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
              type=click.Choice(["combined", "prototype", "nearest", "forest", "rule"]),
              help="The place learner (docs/semantic.md).")
@click.option("--balanced", is_flag=True, help="Assume the objects spread over the receptacles like the examples "
              "do, and assign them jointly (off by default; docs/semantic.md).")
@click.option("--rules/--no-rules", "show_rules", default=False, help="Print each scenario's rule per receptacle.")
@friendly_errors
def tidy(file, output, method, balanced, show_rules) -> None:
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
    result = run_tidy(scenarios, method=method, balanced=balanced)
    atomic_write_text(output, json.dumps(result, indent=1, ensure_ascii=False) + "\n")
    if show_rules:
        for s in result["scenarios"]:
            rules = "; ".join(f"{place}: {words}" for place, words in s["rules"].items())
            click.echo(f"scenario {s['scenario']}: {rules}")
    if result["accuracy"] is not None:
        info(f"{method}: {result['correct']}/{result['total']} = {result['accuracy']:.1%} correct -> {output}")
    else:
        info(f"{method}: {sum(len(s['predictions']) for s in result['scenarios'])} objects placed -> {output}")
