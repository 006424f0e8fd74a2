"""Foundation commands: annotate, simulate, render."""

from __future__ import annotations

from pathlib import Path

import click

from ..core.annotation import annotate as annotate_scene
from ..core.annotation import changed_labels, off_desk_ids
from ..core.catalogue import load_catalogue
from ..core.files import atomic_dir
from ..core.reading import listed
from ..core.scenefile import MAX_OBJECTS, Problem, SceneFileError, read_scenes, write_scenes
from ..datasets.simulate import POPULATIONS, SYNTHETIC_RULES, simulate_study, simulate_synthetic
from ..errors import InputError
from ..render import png_names, render_compare, render_scene
from . import main
from ._common import (
    desk_size_option,
    friendly_errors,
    info,
    plural,
    progress,
    refuse_empty,
    refuse_input_as_output,
    seed_option,
)


@main.command()
@click.argument("scenes", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("-o", "--output", callback=refuse_empty, default="-", show_default=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Where to write the annotated scenes ('-' for stdout).")
@friendly_errors
def annotate(scenes: str, output: str) -> None:
    """Add spatial relations (quadrants and pairwise directions) to placed SCENES.

    Relations follow docs/format.md. Unplaced scenes are an error.
    """
    refuse_input_as_output([("-o", output)], scenes)
    data = read_scenes(scenes)
    # every unplaced scene at once, naming the file (annotate_scene would stop at the first)
    unplaced = []
    for s in data:
        off = off_desk_ids(s)  # objects in a drawer or on a shelf have no position, by design
        # a polygon gives a centre
        ids = [o.id for o in s.objects if not o.placed and o.polygon is None and o.id not in off]
        if ids:
            unplaced.append(Problem(scenes, None, f"object{'s' if len(ids) > 1 else ''} {listed(ids)} not placed "
                                    "(no x/y), cannot annotate; organize the scene first (deskorg organize)", s.scene))
    if unplaced:
        raise SceneFileError(unplaced)
    out = [annotate_scene(s) for s in progress(data, "annotating")]
    replaced = sum(changed_labels(a.relations, b.relations) for a, b in zip(data, out))
    n = write_scenes(out, output)
    if replaced:
        info(f"replaced {replaced} given relation labels that contradicted the positions")
    if output != "-":
        info(f"annotated {plural(n, 'scene')} -> {output}")


@main.group()
def simulate() -> None:
    """Generate data sets: the study's synthetic scenes, simulated study participants, or a desk photo."""


#: the most scenes one simulate run writes (a million 7-object scenes are ~2 GB, the readers' limit)
MAX_SIMULATED_SCENES = 1_000_000


@simulate.command("synthetic")
@click.option("--scenes", default=30, show_default=True, type=click.IntRange(1, MAX_SIMULATED_SCENES),
              help="Number of scenes.")
@click.option("--noise", default=0.0, show_default=True, type=click.FloatRange(0, 1),
              help="Stochasticity p: each attribute is replaced by another value with probability p.")
@click.option("--rules", default="study", show_default=True, type=click.Choice(list(SYNTHETIC_RULES)),
              help="study: rules the desk MLN's formulas express; lexicographic: deskorg's earlier, harder rules.")
@click.option("--catalogue", type=click.Path(exists=True, dir_okay=False), help="Object catalogue (JSON).")
@seed_option
@click.option("-o", "--output", callback=refuse_empty, default="-", show_default=True,
              type=click.Path(dir_okay=False, allow_dash=True), help="Where to write the scenes ('-' for stdout).")
@friendly_errors
def simulate_synthetic_cmd(scenes: int, noise: float, rules: str, catalogue: str | None, seed: int,
                           output: str) -> None:
    """The study's synthetic data: 6-9 objects per scene placed by fixed rules (docs/simulate.md)."""
    refuse_input_as_output([("-o", output)], catalogue)
    data = simulate_synthetic(scenes, noise=noise, seed=seed, rules=rules,
                              catalogue=load_catalogue(catalogue) if catalogue else None)
    n = write_scenes(data, output)
    if output != "-":
        info(f"wrote {n} synthetic scenes ({rules} rules, noise {noise:g}, seed {seed}) -> {output}")


@simulate.command("study")
@click.option("--participants", default=11, show_default=True, type=click.IntRange(1, MAX_SIMULATED_SCENES),
              help="Simulated participants, each with their own habits.")
@click.option("--scenes", default=30, show_default=True, type=click.IntRange(1, MAX_SIMULATED_SCENES),
              help="Scenes per participant.")
@click.option("--objects", default=7, show_default=True, type=click.IntRange(1, MAX_OBJECTS),
              help="Objects per scene.")
@click.option("--population", default="study", show_default=True, type=click.Choice(list(POPULATIONS)),
              help="How the simulated people organize (docs/simulate.md).")
@click.option("--catalogue", type=click.Path(exists=True, dir_okay=False), help="Object catalogue (JSON).")
@seed_option
@click.option("-o", "--output", callback=refuse_empty, default="-", show_default=True,
              type=click.Path(dir_okay=False, allow_dash=True), help="Where to write the scenes ('-' for stdout).")
@friendly_errors
def simulate_study_cmd(participants: int, scenes: int, objects: int, population: str, catalogue: str | None,
                       seed: int, output: str) -> None:
    """Data shaped like the study's: simulated participants with their own habits (docs/simulate.md).

    The data shows what the population assumes; it is no evidence about real people.
    """
    refuse_input_as_output([("-o", output)], catalogue)
    if participants * scenes > MAX_SIMULATED_SCENES:
        raise InputError(f"--participants {participants} x --scenes {scenes} is {participants * scenes:,} scenes, "
                         f"expected at most {MAX_SIMULATED_SCENES:,}")
    data = simulate_study(participants, scenes, objects, seed=seed, population=population,
                          catalogue=load_catalogue(catalogue) if catalogue else None)
    n = write_scenes(data, output)
    if output != "-":
        info(f"wrote {plural(n, 'scene')} for {plural(participants, population + ' participant')} (seed {seed}) -> {output}")


@simulate.command("photo")
@click.option("--objects", default=6, show_default=True, type=click.IntRange(1, 40), help="Objects on the desk.")
@click.option("--desk-size", default="1.6x0.9", show_default=True, metavar="WxD",
              help="Desk width x depth in metres.")
@seed_option
@click.option("--truth", default=None, type=click.Path(dir_okay=False), callback=refuse_empty,
              help="Also write the scene the photo was drawn from (to compare with what perceive finds).")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), callback=refuse_empty,
              help="The PNG file to write.")
@friendly_errors
def simulate_photo_cmd(objects: int, desk_size: str, seed: int, truth: str | None, output: str) -> None:
    """An overhead photo of a desk with random objects on it, to try `deskorg perceive` without a camera.

    \b
    deskorg simulate photo --objects 6 --seed 1 -o photo.png
    deskorg perceive photo.png --desk-size 1.6x0.9 -o scene.jsonl
    """
    from ..core.files import atomic_write_many
    from ..core.scenefile import dumps_scene
    from ..errors import MissingExtraError

    refuse_input_as_output([("-o", output), ("--truth", truth)])
    desk = desk_size_option(desk_size)
    try:
        import cv2

        from ..perceive.synth import synth_photo
    except ModuleNotFoundError as e:
        raise MissingExtraError("deskorg simulate photo", "vision", e.name) from None
    photo = synth_photo(objects, seed=seed, desk=desk)
    outputs: list = [(output, cv2.imencode(".png", photo.image)[1].tobytes())]
    if truth:
        outputs.append((truth, dumps_scene(photo.scene) + "\n"))
    atomic_write_many(outputs)
    info(f"drew {plural(objects, 'object')} on a {desk.width:g} x {desk.depth:g} m desk (seed {seed}) -> {output}"
         + (f", its scene -> {truth}" if truth else ""))


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, allow_dash=True))
@click.option("-o", "--output", "outdir", callback=refuse_empty, required=True, type=click.Path(file_okay=False),
              help="Directory for the PNG files.")
@click.option("--compare", is_flag=True,
              help="Draw the scenes the FILES share side by side, one row per file (like Truth / RF / Random).")
@click.option("--title", "titles", multiple=True, help="Row title per file with --compare (default: file name).")
@click.option("--limit", default=None, type=click.IntRange(1),
              help="Draw at most this many scenes (default: all; 5 with --compare).")
@friendly_errors
def render(files: tuple[str, ...], outdir: str, compare: bool, titles: tuple[str, ...], limit: int | None) -> None:
    """Draw scenes top-down: one PNG per scene, or several FILES side by side with --compare.

    \b
    deskorg render scenes.jsonl -o pics/
    deskorg render -o pics/ --compare truth.jsonl forest.jsonl random.jsonl
    """
    refuse_input_as_output([("-o", outdir)], *files)
    out = Path(outdir)
    if compare:
        if len(titles) not in (0, len(files)):
            raise InputError(f"--title given {len(titles)} times for {len(files)} files; give one per file or none")
        rows = [(titles[i] if titles else Path(f).stem, read_scenes(f)) for i, f in enumerate(files)]
        chosen = render_compare(rows, out / "compare.png", max_scenes=limit or 5)
        info(f"drew scenes {', '.join(chosen)} from {plural(len(files), 'file')} -> {out / 'compare.png'}")
        return
    data = [s for f in files for s in read_scenes(f)][:limit]
    # drawn into a temporary folder swapped in whole: a failure half-way leaves the old pictures as they were
    names = png_names(data)  # distinct files for distinct ids, checked before anything is drawn
    with atomic_dir(out) as tmp:
        for s, name in zip(progress(data, "rendering"), names):
            render_scene(s, tmp / name)
    info(f"drew {plural(len(data), 'scene')} -> {out}/")
    # an unplaced object has nothing to draw: say so rather than leave an empty-looking desk unexplained
    n_unplaced = sum(1 for s in data if any(not o.placed and o.polygon is None for o in s.objects))
    if n_unplaced:
        info(f"note: {plural(n_unplaced, 'scene')} with unplaced objects (no x/y): those objects are not drawn; see deskorg organize")
