"""``deskorg train`` and ``deskorg organize``: learn a person's desk, then organize new desks."""

from __future__ import annotations

import sys
from contextlib import ExitStack
from dataclasses import replace

import click

from ..core.annotation import check_relations
from ..core.domain import Scene
from ..core.files import atomic_dir, check_output_dir, check_output_file
from ..core.geometry import bounds
from ..core.scenefile import SceneFileError, read_scenes, write_scenes
from ..errors import InputError, LayoutError
from ..models.base import DECODES, capabilities
from ..models.persistence import load_model, save_model
from ..models.registry import MODELS, make_model, model_name, unorganizable
from ..organize.decoding import DECODERS
from . import main
from ._common import (
    friendly_errors,
    info,
    model_params,
    plural,
    progress,
    refuse_empty,
    refuse_input_as_output,
    renamed_option,
    seed_option,
)


@main.command()
@click.argument("data", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--model", "model", default="forest", show_default=True, type=click.Choice(list(MODELS)),
              help="Model to train (docs/model-format.md lists them).")
@click.option("--modalities", default="HUV", show_default=True,
              help="Attributes to learn from: any of H (weight, rigidity), U (utility), V (color, shape, size), "
                   "S (the name embedding; forests only).")
@click.option("--person", default=None, help="Train a tailored model on this person's scenes only "
                                              "(default: a generalized model on everyone's).")
@click.option("--decode", type=click.Choice(list(DECODERS)), default=None,
              help="Decoder stored with the model (default: joint); `organize --decode` overrides it.")
@click.option("--quad-slack", type=float, default=None,
              help="The joint decoder's quadrant budget stored with the model: expected quadrant score per object "
                   "it may give away for relations, 0 to 1 (default 0: the argmax quadrants; docs/decoding.md).")
@click.option("--param", "param_specs", multiple=True, metavar="[MODEL.]NAME=VALUE",
              help="Another hyper-parameter of the model, e.g. mln.max_iter=5000 or max_iter=5000 (one model "
                   "runs here; repeatable; docs/model-format.md lists them).")
@seed_option
@click.option("-o", "--output", callback=refuse_empty, required=True, type=click.Path(dir_okay=False), help="Model file to write.")
@click.option("--recompute-relations", is_flag=True,
              help="Recompute relations that contradict the positions instead of stopping with an error.")
@friendly_errors
def train(data: str, model: str, modalities: str, person: str | None, decode: str | None,
          quad_slack: float | None, param_specs: tuple[str, ...], seed: int, output: str,
          recompute_relations: bool) -> None:
    """Learn how a person (or everyone) organizes a desk from placed scenes in DATA.

    \b
    deskorg train study.jsonl --model forest --modalities HUV --person p01 -o p01.model
    deskorg train study.jsonl --model forest-anyk -o everyone.model
    deskorg train study.jsonl --model mln --param max_iter=5000 -o everyone-mln.model
    """
    refuse_input_as_output([("-o", output)], data)
    extra = model_params(param_specs, [model]).get(model, {})
    for name, option in (("modalities", "--modalities"), ("random_state", "--seed"), ("decode", "--decode"),
                         ("quad_slack", "--quad-slack")):
        if name in extra:
            raise click.UsageError(f"--param {name}=...: use {option} instead")
    scenes, n_fixed = check_relations(read_scenes(data), data, recompute=recompute_relations)
    if n_fixed:
        info(f"recomputed {n_fixed} relation labels that contradicted the positions")
    if person is not None:
        known = sorted({s.person for s in scenes if s.person is not None})
        scenes = [s for s in scenes if s.person == person]
        if not scenes:
            raise InputError(f"--person {person!r}: no scenes of that person in {data}; "
                             f"known people: {', '.join(known) if known else 'none (the scenes name no person)'}")
    params = {**extra, "modalities": modalities, "random_state": seed}
    if decode is not None:
        params["decode"] = decode
    if quad_slack is not None:
        params["quad_slack"] = quad_slack
    m = make_model(model, **params)
    mods = m.checked_modalities()  # a bad --modalities fails before the "training ..." line
    info(f"training {model} ({mods}) on {plural(len(scenes), 'scene')} "
         f"({'tailored to ' + person if person else 'generalized'})")
    try:
        m.fit(scenes)
    except SceneFileError:
        raise  # its problems name the file already
    except InputError as e:  # a scene the model cannot learn from: say which file
        raise InputError(f"{data}: {e}") from None
    save_model(m, output)
    info(f"wrote {output}")
    if getattr(m, "converged_", True) is False:
        _warn_not_converged(m, output)


def _warn_not_converged(m, output: str) -> None:
    # the model is still written (its weights are the best found), but a user must know they may be off
    n, limit = int(getattr(m, "n_iter_", 0)), getattr(m, "max_iter", None)
    if limit is not None and n >= int(limit):
        why = (f"stopped at its iteration limit ({plural(n, 'L-BFGS iteration')}) without converging; "
               f"raise the limit with --param max_iter=N (now {limit})")
    else:
        why = f"stopped after {plural(n, 'L-BFGS iteration')} without converging (no further improvement found)"
    click.echo(f"warning: weight learning {why}; the weights in {output} may be off", err=True)


@main.command()
@click.argument("objects", type=click.Path(dir_okay=False, allow_dash=True))
@renamed_option("--model-file", "--model", "model_path", required=True, type=click.Path(dir_okay=False),
                help="Model file written by `deskorg train`.")
@click.option("-o", "--output", callback=refuse_empty, default="-", show_default=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Where to write the organized scenes ('-' for stdout).")
@click.option("--png", "png_dir", callback=refuse_empty, default=None, type=click.Path(file_okay=False),
              help="Also draw each organized scene into this directory.")
@click.option("--decode", type=click.Choice(list(DECODERS)), default=None,
              help="How predictions become consistent relations (default: the model's own setting).")
@click.option("--keep-going", is_flag=True,
              help="Leave out (and report) scenes whose objects cannot be laid out instead of stopping; "
                   "exit status 1 if any was left out.")
@click.option("--places-from", "places_from", default=None, type=click.Path(dir_okay=False),
              help="Organized scenes with named places to learn from: each object of a scene that names places "
                   "goes to the place where similar objects went, and is laid out inside it (docs/semantic.md).")
@friendly_errors
def organize(objects: str, model_path: str, output: str, png_dir: str | None, decode: str | None,
             keep_going: bool, places_from: str | None) -> None:
    """Organize the scenes in OBJECTS: write them placed (x, y) with their relations.

    Positions already in OBJECTS are ignored. Conflicts between predictions that the
    decoder met and resolved are counted on stderr.

    \b
    deskorg organize --model-file p01.model new-desks.jsonl -o organized.jsonl --png pictures/
    cat new-desks.jsonl | deskorg organize --model-file p01.model - > organized.jsonl
    """
    refuse_input_as_output([("-o", output), ("--png", png_dir)], objects, model_path, places_from)
    # both outputs checked before any work, and nothing created yet: a bad --png, -o or --model leaves
    # every output as it was (the folder is made only when the pictures are swapped in)
    for option, value, check in (("-o", output, check_output_file), ("--png", png_dir, check_output_dir)):
        if value is not None and value != "-":
            try:
                check(value)
            except OSError as e:
                raise InputError(f"{option} {value!r}: {e.strerror}") from None
    model = load_model(model_path)
    name = model_name(model)
    scenes = [_unplaced(s) for s in read_scenes(objects)]
    # too many objects for the desk or the model: say so before any prediction or decoding
    refused = unorganizable(scenes, model, objects)
    if refused and not keep_going:
        raise SceneFileError(refused)
    for p in refused:
        info(f"left out: {p}")
    gone = {p.scene for p in refused}
    scenes = [s for s in scenes if s.scene not in gone]
    if DECODES not in capabilities(model) and decode is not None:
        info(f"note: model {name!r} does not decode predictions; --decode {decode} is ignored")
        decode = None
    try:
        res = model.organize_counted(scenes, method=decode, keep_going=keep_going, progress=progress)
    except LayoutError as e:  # it names the scene: say which file too
        raise LayoutError(f"{objects}: {e}") from None
    except InputError as e:  # e.g. a missing attribute or a scene size the model refuses: say which file
        raise InputError(f"{objects}: {e}") from None
    out = res.scenes
    placer = getattr(model, "places_", None)
    if places_from is not None or (placer is not None and any(s.places for s in out)):
        # named places: predicted by the names (S), then the objects laid out inside; --places-from's
        # examples win over those the model file holds
        from ..semantic.desk import place_scenes

        if places_from is not None:
            named = place_scenes(read_scenes(places_from), [s for s in out if s.places])
            source = places_from
        else:
            named = place_scenes([], [s for s in out if s.places], placer=placer)
            source = f"the {plural(len(placer.names_), 'example')} in {model_path}"
        by_id = {s.scene: s for s in named}
        out = [by_id.get(s.scene, s) for s in out]
        info(f"put the objects of {plural(len(named), 'scene')} in their named places (learned from {source})")
    skipped = [p.scene for p in refused] + [scene for scene, _ in res.left_out]
    for _, why in res.left_out:
        info(f"left out: {why}")
    how = f" ({res.method} decoding)" if res.method else ""
    info(f"organized {plural(len(out), 'scene')} with {name}{how}: {plural(res.conflicts, 'conflict')} met, {res.resolved} resolved")
    with ExitStack() as stack:
        # the pictures are drawn into a temporary folder first and the scenes written last: a failure while
        # drawing (a full disk, an unwritable folder) leaves -o and --png both as they were
        if png_dir is not None:
            from .. import render as render_mod  # matplotlib only when drawing

            names = render_mod.png_names(out)
            tmp = stack.enter_context(atomic_dir(png_dir))  # swapped in whole when the block ends
            for s, png in zip(progress(out, "drawing"), names):
                render_mod.render_scene(s, tmp / png, title=f"{s.scene} ({name})")
        write_scenes(out, output)
    if output != "-":
        info(f"wrote {output}")
    if png_dir is not None:
        info(f"drew {plural(len(out), 'scene')} -> {png_dir.rstrip('/')}/")
    if skipped:
        info(f"{plural(len(skipped), 'scene')} left out (could not be laid out): {', '.join(skipped)}")
    if skipped:
        sys.exit(1)


def _unplaced(scene: Scene) -> Scene:
    """The scene without positions or relations; a polygon-only footprint (e.g. from a photo) becomes w x d."""
    objs = []
    for o in scene.objects:
        if (o.w is None or o.d is None) and o.polygon is not None:
            x0, y0, x1, y1 = bounds(o)
            o = replace(o, w=x1 - x0, d=y1 - y0)
        objs.append(o.unplaced())
    return scene.with_objects(objs)
