"""``deskorg demo``: the study end to end on the bundled data."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ..core.annotation import annotate
from ..core.describe import summarize, summary_markdown
from ..core.domain import MODALITY_SETS
from ..core.files import atomic_write_text
from ..core.scenefile import write_scenes
from ..datasets.simulate import simulate_study
from ..datasets.study import STUDY_POPULATION, STUDY_SEED, STUDY_SHAPE, load_study
from ..render import render_compare, render_scene, safe_name
from ..robot.registry import single_arm_robots
from . import main
from ._common import friendly_errors, info, jobs_option, output_dir, progress, quiet_option, refuse_empty, seed_option

#: what --quick shrinks the run to: enough to exercise every stage in well under a minute
QUICK = {"participants": 4, "scenes": 10, "modalities": ("V", "HV", "HUV"), "folds": 3}


def _evaluation_models() -> tuple[str, ...]:
    from ..models.registry import MODEL_NAMES
    return tuple(m for m in ("forest", "mln", "random") if m in MODEL_NAMES)


def results_table(aggregates, modalities) -> str:
    """The headline results as a Markdown table: per protocol and model, the decoded accuracy (what a user gets)
    for each modality set, with its 95% confidence interval, pooled over people."""
    mods = [m for m in ("V", "HV", "HUV") if m in modalities] or list(modalities)
    cell = {(a["protocol"], a["model"], a["modalities"]): a for a in aggregates
            if a["person"] is None and a.get("noise") is None}
    rows = list(dict.fromkeys((p, m) for p, m, _ in cell))
    out = ["| protocol | model | " + " | ".join(mods) + " |", "|---|---|" + "---|" * len(mods)]
    for p, m in rows:
        vals = []
        for mod in mods:
            a = cell.get((p, m, mod))
            ci = a.get("ci95") if a else None
            vals.append("" if a is None else f"{a['accuracy']:.1%}" + (f" [{ci[0]:.1%}, {ci[1]:.1%}]" if ci else ""))
        out.append(f"| {p} | {m} | " + " | ".join(vals) + " |")
    return "\n".join(out) + "\n"


def _held_out(scenes, per_person: int = 1):
    """The last ``per_person`` scenes of every person, and the rest."""
    by_person: dict = {}
    for s in scenes:
        by_person.setdefault(s.person, []).append(s)
    test = [s for group in by_person.values() for s in group[-per_person:]]
    ids = {s.scene for s in test}
    return [s for s in scenes if s.scene not in ids], test


@main.command()
@click.option("-o", "--output", "outdir", callback=refuse_empty, default=None, type=click.Path(file_okay=False),
              help="Directory for everything the demo writes (required from 0.3.0; now: demo-out).")
@seed_option
@click.option("--quick", is_flag=True,
              help="A smaller run (4 people x 10 scenes, V/HV/HUV, 3 folds) for tests and a first look.")
@click.option("--pictures", default=5, show_default=True, type=click.IntRange(0), help="Scenes to draw.")
@jobs_option
@click.option("--robot", type=click.Choice(single_arm_robots()), default=None,
              help="Instead of the study: the closed loop on a simulated Panda (photo, perceive, organize, plan, "
                   "execute, photo, perceive; docs/plan.md).")
@click.option("--objects", "n_objects", default=5, show_default=True, type=click.IntRange(2, 8),
              help="Objects on the desk, with --robot.")
@quiet_option
@friendly_errors
def demo(outdir: str, seed: int, quick: bool, pictures: int, jobs: int, robot: str | None, n_objects: int) -> None:
    """Run the study end to end on the bundled data and write everything to a directory.

    With --robot: photograph a messy desk, perceive it, organize it with a vision-only forest trained on the
    bundled study, plan for the arm, execute the plan on the simulated arm (MuJoCo), photograph and perceive
    the result, and report the executed desk's relation accuracy against the model's goal, with a
    side-by-side picture (before, goal, after).

    \b
    1. simulate the bundled data set (11 participants x 30 scenes x 7 objects of the 'study'
       population, docs/simulate.md) and annotate it;
    2. evaluate tailored and generalized 5-fold cross-validation for every modality set and every
       model (forest, mln when available, random), with confidence intervals and Welch's t-tests;
    3. train a generalized forest, organize each person's held-out scene with it and at random,
       and draw Truth / forest / random side by side;
    4. write report.md / report.html with the tables, tests and figures.
    """
    outdir = output_dir("-o", outdir, "demo-out")
    if robot is not None:
        _robot_demo(Path(outdir), robot, n_objects, seed)
        return
    import time

    from ..experiments.progress import duration
    from ..experiments.report import write_report
    from ..experiments.run import run_experiment
    from ..models.registry import make_model

    t0 = time.monotonic()
    out = Path(outdir)
    shape = dict(STUDY_SHAPE, participants=QUICK["participants"], scenes=QUICK["scenes"]) if quick else STUDY_SHAPE
    modalities = QUICK["modalities"] if quick else MODALITY_SETS
    folds = QUICK["folds"] if quick else 5

    info(f"1/4 simulating {shape['participants']} {STUDY_POPULATION}-population participants x {shape['scenes']} "
         f"scenes x {shape['objects']} objects (seed {seed}); simulated data shows what the population assumes, "
         "not evidence for the paper")
    scenes = simulate_study(**shape, seed=seed, population=STUDY_POPULATION)
    scenes = [annotate(s) for s in progress(scenes, "annotating")]
    if not quick and seed == STUDY_SEED:
        bundled = load_study()
        same = len(scenes) == len(bundled) and all(
            a == b and a.relations == b.relations for a, b in zip(scenes, bundled))
        info(f"    bundled data set reproduced: {'yes' if same else 'NO'}")
    write_scenes(scenes, out / "data.jsonl")
    summary = summarize(scenes)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    atomic_write_text(out / "summary.md", summary_markdown(summary, "deskorg demo: simulated study data"))
    for s in progress(scenes[:pictures], "drawing scenes"):
        render_scene(s, out / "scenes" / f"{safe_name(s.scene)}.png")

    models = _evaluation_models()
    info(f"2/4 evaluating {', '.join(models)} x {len(modalities)} modality sets, tailored and generalized, "
         f"{folds}-fold")
    results = run_experiment(scenes, ("tailored", "generalized"), models, modalities=modalities, folds=folds,
                             seed=seed, n_jobs=jobs, progress=progress, source="deskorg demo")

    info(f"    ({duration(time.monotonic() - t0)} so far)")
    info("3/4 organizing each person's held-out scene with a generalized forest and at random")
    train, test = _held_out(scenes)
    inputs = [s.unplaced() for s in test]
    forest = make_model("forest", modalities="HUV", random_state=seed).fit(train)
    organized = {"Truth": test,
                 "forest": forest.organize(inputs),
                 "random": make_model("random", random_state=seed).fit(train).organize(inputs)}
    for name, data in organized.items():
        write_scenes(data, out / "organized" / f"{name.lower()}.jsonl")
    chosen = render_compare(list(organized.items()), out / "organized" / "compare.png", max_scenes=max(pictures, 1))

    info("4/4 writing the report")
    write_report(results, out / "evaluation")
    info(f"    held-out scenes drawn: {', '.join(chosen)}")
    table = results_table(results.aggregates, modalities)
    # the results on stdout (the status lines stay on stderr) and at the top of summary.md
    click.echo("Relation accuracy of the organized desks (decoded; 95% CI; mean over people and folds):\n")
    click.echo(table)
    atomic_write_text(out / "summary.md", "# deskorg demo\n\n## Results\n\n"
                      f"Relation accuracy of the organized desks, decoded (what a user gets), with the 95% "
                      f"confidence interval over people and folds; {folds}-fold cross-validation on the simulated "
                      f"data below. Every figure, the t-tests and the independent scoring: "
                      f"[evaluation/report.md](evaluation/report.md).\n\n{table}\n"
                      + summary_markdown(summary, "The simulated study data").replace("# ", "## ", 1))
    info(f"wrote data.jsonl, summary.*, scenes/, evaluation/ (results.json, results.csv, report.md, report.html) "
         f"and organized/ (compare.png) -> {out}/ in {duration(time.monotonic() - t0)}")


def _robot_demo(out: Path, robot: str, n_objects: int, seed: int) -> None:
    """``deskorg demo --robot``: the closed loop of :mod:`deskorg.robot.loop`, written to ``out``."""
    import cv2

    from ..core.files import atomic_write_many
    from ..core.scenefile import dumps_scene
    from ..robot.loop import closed_loop, side_by_side
    from ..robot.planfile import dumps_plan

    r = closed_loop(robot, n_objects, seed, on_stage=lambda m: info("    " + m))
    rep = r.report()
    for line in r.refusals:
        info(f"    refused: {line.splitlines()[0]}")
    for s, cause in zip(r.sim.step_outcomes, r.causes()):
        info(f"    step {s.step} {s.object}: {s.outcome}"
             + (f", {s.error_m * 1000:.1f} mm from its place" if s.error_m is not None else "")
             + (f" ({cause})" if cause else ""))
    info(f"    relation accuracy of the executed desk against the model's goal: "
         f"{rep['relation_accuracy_executed']:.1%} ({rep['relations_executed']}); as perceived in the after photo: "
         + (f"{rep['relation_accuracy_perceived_after']:.1%} ({rep['relations_perceived_after']})"
            if rep["relation_accuracy_perceived_after"] is not None else
            f"not scored ({rep['perceived_objects_after']} objects perceived of {rep['objects']})"))
    from dataclasses import replace

    sid = r.perceived.scene
    scenes = "".join(dumps_scene(replace(x, scene=f"{sid}-{tag}")) + "\n" for x, tag in (
        (r.truth, "truth"), (r.perceived, "perceived"), (r.goal, "goal"), (r.executed, "executed")))
    atomic_write_many([(out / "before.png", cv2.imencode(".png", r.before_photo)[1].tobytes()),
                       (out / "after.png", cv2.imencode(".png", r.after_photo)[1].tobytes()),
                       (out / "side_by_side.png", side_by_side(r)), (out / "plan.json", dumps_plan(r.plan)),
                       (out / "scenes.jsonl", scenes), (out / "report.json", json.dumps(rep, indent=2) + "\n")])
    info(f"wrote before.png, after.png, side_by_side.png, plan.json, scenes.jsonl (truth, perceived, goal, "
         f"executed) and report.json -> {out}/")
