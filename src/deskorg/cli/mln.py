"""``deskorg explain`` and ``deskorg mln ...``: read, learn, query and export Markov logic networks."""

from __future__ import annotations

import sys

import click

from ..core.files import atomic_write_many, atomic_write_text
from ..errors import InputError
from . import main
from ._common import (
    deprecated,
    friendly_errors,
    info,
    progress,
    refuse_empty,
    refuse_input_as_output,
    renamed_option,
    seed_option,
)


@main.command()
@click.argument("old_model_path", metavar="[MODEL]", required=False, type=click.Path(dir_okay=False))
@click.option("--model-file", "model_path", type=click.Path(dir_okay=False),
              help="Model file written by `deskorg train` (a positional MODEL is the old spelling).")
@click.option("--top", default=10, show_default=True, type=click.IntRange(1), help="How many formulas (or features) to list.")
@friendly_errors
def explain(old_model_path: str | None, model_path: str | None, top: int) -> None:
    """List the strongest reasons of a trained MODEL: formulas with the largest weights (mln) or the
    most used features (forests), each with a plain sentence.

    When its training scenes named places, then each place with its rule: the category words that
    describe what went there (docs/semantic.md).

    \b
    deskorg train study.jsonl --model mln --person p01 -o p01-mln.model
    deskorg explain --model-file p01-mln.model --top 5
    """
    if old_model_path is not None:
        if model_path is not None:
            raise click.UsageError("MODEL is the old spelling of --model-file; give --model-file once")
        deprecated(f"explain {old_model_path} (a positional MODEL)", f"explain --model-file {old_model_path}")
        model_path = old_model_path
    if model_path is None:
        raise click.UsageError("Missing option '--model-file'.")
    from ..models.base import FORMULAS, TREES, capabilities
    from ..models.explanations import explain as explain_fn
    from ..models.explanations import place_rules
    from ..models.persistence import load_model

    model = load_model(model_path)
    rules = place_rules(model)
    if not rules or capabilities(model) & {FORMULAS, TREES}:  # a model with neither still has its places to say
        try:
            reasons = explain_fn(model, top)
        except InputError as e:  # e.g. a random model: say which file
            raise InputError(f"{model_path}: {e}") from None
        for e in reasons:
            click.echo(f"{e.weight:9.3f}  {e.formula}")
            click.echo(f"           {e.sentence}")
    if rules:
        click.echo("places, each with its rule (induced from the training examples):")
        for place, words in rules.items():
            click.echo(f"  {place}: {words}")


@main.group()
def mln() -> None:
    """Markov logic networks: the desk MLN, learning and querying .mln/.db files, pracmln export.

    Formats: docs/mln-format.md.
    """


def _write(text: str, output: str | None) -> None:
    if output in (None, "-"):
        sys.stdout.write(text)
    else:
        atomic_write_text(output, text)
        info(f"wrote {output}")


@mln.command("desk")
@click.option("--modalities", default="HUV", show_default=True, help="Any of H, U, V.")
@click.option("--formulas", "formulas_path", type=click.Path(exists=True, dir_okay=False),
              help="A file of extra formula lines to add.")
@click.option("-o", "--output", callback=refuse_empty, default="-", show_default=True,
              type=click.Path(dir_okay=False, allow_dash=True), help="Where to write the MLN ('-' for stdout).")
@friendly_errors
def desk_cmd(modalities: str, formulas_path: str | None, output: str | None) -> None:
    """Print the study's desk MLN for a modality set (unlearned: all weights 0).

    Constants are written as pracmln wants them (Red, not red), as `mln export --scenes` writes the
    data, so the two files learn together (with `deskorg mln learn` or pracmln).
    """
    from ..mln.export import pracmln_mln_text
    from ..models.mln import desk_mln

    refuse_input_as_output([("-o", output)], formulas_path)
    extra = None
    if formulas_path:  # the shared reader: no device, FIFO, oversized or non-UTF-8 file is read
        from ..core.reading import read_text
        from ..mln.parse import read_error

        extra, formulas_path = read_text(formulas_path, "an .mln formulas file", read_error)
    _write(pracmln_mln_text(desk_mln(modalities, extra, formulas_path or "<formulas>")), output)


@mln.command("export")
@renamed_option("--model-file", "--model", "model_path", type=click.Path(exists=True, dir_okay=False),
                help="A trained mln model: write its learned MLN (every +? expanded, weights filled in).")
@click.option("--scenes", "scenes_path", type=click.Path(allow_dash=True, dir_okay=False),
              help="Scenes to write as evidence databases (one per scene, separated by ---).")
@click.option("--modalities", default=None, help="Attributes written for --scenes (default: the model's, or HUV).")
@click.option("--no-truth", is_flag=True, help="Write only the attributes, not the quadrants and relations.")
@click.option("-o", "--output", "stem", callback=refuse_empty, default=None, type=click.Path(dir_okay=False),
              help="Where to write: STEM.mln (the model's MLN) and STEM.db (the scenes); a name ending in .mln or "
                   ".db stands for its stem.")
@click.option("--mln-out", callback=refuse_empty, default=None, type=click.Path(dir_okay=False), hidden=True)
@click.option("--db-out", callback=refuse_empty, default=None, type=click.Path(dir_okay=False), hidden=True)
@friendly_errors
def export_cmd(model_path, scenes_path, modalities, no_truth, stem, mln_out, db_out) -> None:
    """Write a trained MLN and/or a scene set as .mln/.db files that pracmln reads.

    \b
    deskorg mln export --model-file p01-mln.model -o p01             # p01.mln
    deskorg mln export --scenes study.jsonl --modalities HUV -o study  # study.db
    deskorg mln export --model-file p01-mln.model --scenes study.jsonl -o p01   # both
    """
    if (mln_out or db_out) and stem:
        raise click.UsageError("--mln-out/--db-out are the old spellings of -o; give -o alone")
    for old, value in (("--mln-out", mln_out), ("--db-out", db_out)):
        if value:
            deprecated(f"mln export {old} {value}", "mln export -o STEM (writes STEM.mln and STEM.db)")
    if stem:
        base = stem.removesuffix(".mln") if stem.endswith(".mln") else stem.removesuffix(".db")
        mln_out = base + ".mln" if model_path else None
        db_out = base + ".db" if scenes_path else None
    from ..core.scenefile import read_scenes
    from ..mln.export import pracmln_db_text, pracmln_mln_text
    from ..models.mln import desk_mln, scene_database
    from ..models.persistence import load_model
    from ..models.registry import model_name

    refuse_input_as_output([("--mln-out", mln_out), ("--db-out", db_out)], model_path, scenes_path)
    if not model_path and not scenes_path:
        raise click.UsageError("give --model-file, --scenes or both")
    model = None
    if model_path:
        model = load_model(model_path)
        if model_name(model) != "mln":
            raise InputError(f"{model_path}: is a {model_name(model)!r} model; only mln models have formulas")
        if not mln_out:
            raise click.UsageError("--model-file needs -o STEM (where STEM.mln goes)")
    if scenes_path and not db_out:
        raise click.UsageError("--scenes needs -o STEM (where STEM.db goes)")
    mods = modalities or (model.modalities_ if model is not None else "HUV")
    texts = []
    if model is not None:
        texts.append((pracmln_mln_text(model.learned_mln()), mln_out))
    if scenes_path:
        scenes = read_scenes(scenes_path)
        if not no_truth:  # as train does: contradicting relations must not become training data
            from ..core.annotation import check_relations

            scenes, _ = check_relations(scenes, scenes_path)
        desk = desk_mln(mods)
        # pracmln needs a value for every dir(o, o, ?) block in training data: NONE
        dbs = [scene_database(s, desk, mods, truth=not no_truth, self_relation="NONE") for s in scenes]
        texts.append((pracmln_db_text(dbs), db_out))
    # everything is built, then written as one step: a failure on the second file leaves the first as it was
    atomic_write_many([(out, text) for text, out in texts])
    info(f"wrote {' and '.join(out for _, out in texts)}")


@mln.command("import")
@click.argument("mln_path", metavar="MLN", type=click.Path(exists=True, dir_okay=False))
@click.option("--modalities", default=None, help="Default: inferred from the attribute predicates declared.")
@click.option("-o", "--output", callback=refuse_empty, required=True, type=click.Path(dir_okay=False), help="Model file to write.")
@friendly_errors
def import_cmd(mln_path: str, modalities: str | None, output: str) -> None:
    """Make an mln model from a learned desk MLN file (e.g. one exported for pracmln, or learned by it)."""
    from ..mln.parse import read_mln
    from ..models.mln import organizer_from_mln
    from ..models.persistence import save_model

    refuse_input_as_output([("-o", output)], mln_path)
    model = organizer_from_mln(read_mln(mln_path), modalities)
    save_model(model, output)
    info(f"imported {len(model.weights_)} formula weights ({model.modalities_}) -> {output}")


@mln.command("learn")
@click.argument("mln_path", metavar="MLN", type=click.Path(exists=True, dir_okay=False))
@click.argument("db_path", metavar="DB", type=click.Path(exists=True, dir_okay=False))
@click.option("--query", required=True, help="Comma-separated query predicates (all others are evidence).")
@click.option("--sigma", default=1.0, show_default=True, type=click.FloatRange(0, min_open=True),
              help="Gaussian prior standard deviation (smaller: weights pulled harder towards 0).")
@click.option("-o", "--output", callback=refuse_empty, default="-", show_default=True,
              type=click.Path(dir_okay=False, allow_dash=True), help="Where to write the learned MLN ('-' for stdout).")
@friendly_errors
def learn_cmd(mln_path: str, db_path: str, query: str, sigma: float, output: str | None) -> None:
    """Learn the weights of any MLN from training databases; writes the MLN with +? expanded and weights set."""
    from ..mln.export import expanded_mln
    from ..mln.learn import learn
    from ..mln.parse import read_db, read_mln

    refuse_input_as_output([("-o", output)], mln_path, db_path)
    m = read_mln(mln_path)
    dbs = read_db(db_path, m)
    if not any(db.atoms for db in dbs):  # nothing to learn from: the weights would only be the prior's zeros
        raise InputError(f"{db_path}: no ground atoms, expected training evidence such as smokes(Anna)")
    compiled, res = learn(m, dbs, [q.strip() for q in query.split(",") if q.strip()], sigma=sigma,
                          progress=progress)
    info(f"{res.method}: {res.n_blocks} query blocks in {len(dbs)} databases, {res.n_iter} iterations, "
         f"{res.seconds:.2f} s, log-likelihood {res.log_likelihood:.3f}"
         + ("" if res.converged else f" (not converged: {res.message})"))
    _write(expanded_mln(compiled, res.weights).text(), output)


#: the most databases one `mln query` answers
MAX_QUERY_DATABASES = 1_000


@mln.command("query")
@click.argument("mln_path", metavar="MLN", type=click.Path(exists=True, dir_okay=False))
@click.argument("db_path", metavar="DB", type=click.Path(exists=True, dir_okay=False))
@click.option("--query", required=True, help="Comma-separated query predicates (all others are evidence).")
@click.option("--map", "map_", is_flag=True, help="Print the most probable world (integer programming) instead.")
@seed_option
@click.option("-o", "--output", callback=refuse_empty, default="-", show_default=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Where to write the answers ('-' for stdout).")
@friendly_errors
def query_cmd(mln_path: str, db_path: str, query: str, map_: bool, seed: int, output: str = "-") -> None:
    """Marginal probability of every query atom (exact where the network decomposes, else Gibbs sampling)."""
    from ..mln.ground import Compiled, ground
    from ..mln.infer import map_state, marginals
    from ..mln.parse import read_db, read_mln

    refuse_input_as_output([("-o", output)], mln_path, db_path)
    m = read_mln(mln_path)
    dbs = read_db(db_path, m)
    if len(dbs) > MAX_QUERY_DATABASES:  # each is grounded and inferred on its own
        raise InputError(f"{db_path}: {len(dbs):,} databases, expected at most {MAX_QUERY_DATABASES:,} per query "
                         "(split the file)")
    compiled = Compiled(m, [q.strip() for q in query.split(",") if q.strip()], dbs)
    lines: list[str] = []
    for db in progress(dbs, "answering the databases"):
        if len(dbs) > 1:
            lines.append(f"--- {db.name}")
        net = ground(compiled, db)
        if not net.decomposable and not map_:
            info(f"{db.name}: formulas tie query blocks together; marginals by Gibbs sampling")
        if map_:
            state = map_state(net, compiled.init_weights)
        else:
            probs = marginals(net, compiled.init_weights, random_state=seed)
        for b in range(net.n_blocks):
            label = net.block_label(b)
            q = next(q for q in net.preds.values() if q.offset <= b < q.offset + q.count)
            if map_:
                lines.append(f"{label.replace('?', q.values[state[b]])}" if q.functional
                             else f"{'' if state[b] else '!'}{label}")
            elif q.functional:
                for v, val in enumerate(q.values):
                    lines.append(f"{probs[b, v]:.6f}  {label.replace('?', val)}")
            else:
                lines.append(f"{probs[b, 1]:.6f}  {label}")
    _write("".join(line + "\n" for line in lines), output)
