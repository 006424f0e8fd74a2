"""``deskorg demo``: the main job on the bundled data."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..render import render_scene, safe_name
from ..annotate import annotate
from ..datasets import STUDY_SEED, STUDY_SHAPE, load_study
from ..describe import summarize, summary_markdown
from ..files import atomic_write_text
from ..scenefile import write_scenes
from ..simulate import simulate_study
from . import main
from ._common import friendly_errors, info, progress, seed_option


@main.command()
@click.option("-o", "--output", "outdir", default="demo-out", show_default=True, type=click.Path(file_okay=False),
              help="Directory for everything the demo writes.")
@seed_option
@click.option("--quick", is_flag=True, help="A smaller run for tests and a first look.")
@click.option("--pictures", default=5, show_default=True, type=click.IntRange(0), help="Scenes to draw.")
@friendly_errors
def demo(outdir: str, seed: int, quick: bool, pictures: int) -> None:
    """Run the study end to end on the bundled data and write everything to a directory.

    Simulates the bundled study data set (11 participants x 30 scenes x 7 objects), annotates it,
    and writes data.jsonl, summary.json, summary.md and pictures of a few scenes.
    """
    out = Path(outdir)
    shape = dict(STUDY_SHAPE, scenes=6) if quick else STUDY_SHAPE
    info(f"simulating {shape['participants']} participants x {shape['scenes']} scenes x {shape['objects']} objects")
    scenes = simulate_study(**shape, seed=seed)
    scenes = [annotate(s) for s in progress(scenes, "annotating")]
    if not quick and seed == STUDY_SEED:
        bundled = load_study()
        same = [a == b and a.relations == b.relations for a, b in zip(scenes, bundled)]
        info(f"bundled data set reproduced: {'yes' if all(same) and len(same) == len(scenes) else 'NO'}")
    write_scenes(out / "data.jsonl", scenes)
    summary = summarize(scenes)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    atomic_write_text(out / "summary.md", summary_markdown(summary, "deskorg demo: simulated study data"))
    for s in progress(scenes[:pictures], "drawing"):
        render_scene(s, out / "scenes" / f"{safe_name(s.scene)}.png")
    info(f"wrote data.jsonl, summary.json, summary.md and {min(pictures, len(scenes))} pictures -> {out}/")
