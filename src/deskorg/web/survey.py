"""The follow-up survey: each participant rates some of their scenes organised three ways.

For every participant who has submitted all their scenes, ``survey_scenes``
of them are drawn at random and shown three ways, in random order:

* ``own``: as the participant organised it;
* ``model``: organised by a generalised model trained on every *other*
  participant's scenes (leave-one-participant-out: the study trained on
  everyone's non-survey scenes, this never shows a person a desk learned
  from their own answers); by default ``deskorg.models.registry.make_model("forest")``;
* ``random``: every object placed uniformly at random on the desk
  (:func:`deskorg.models.random.place_uniform`, the study's random positioner).

Pictures are rendered once, here, and stored with the survey so that pages
serve them without drawing.
"""

from __future__ import annotations

import threading
from dataclasses import replace
from typing import Callable

import numpy as np

from ..core.scenefile import dumps_scene
from ..errors import DeskorgError, InputError
from ..models.random import place_uniform
from ..render import scene_png
from .db import Database, Study
from .scenes import collected_scenes

#: pictures are drawn one at a time even under a threaded server: without pyplot each has its own Figure, but
#: matplotlib still shares caches between figures that it does not lock for us (the one mathtext parser,
#: the text-metrics and font caches; Figure.draw's own lock does not cover text measured before the draw)
_RENDER_LOCK = threading.Lock()
#: one preparation at a time: a double-clicked "Prepare survey" must not train and draw everything twice
_PREPARE_LOCK = threading.Lock()

CONDITIONS = ("own", "model", "random")


def default_organizer(study: Study):
    """The generalised model of the study: the random forest organiser."""
    from ..models.registry import make_model

    return make_model("forest", random_state=study.seed)


def picture(scene) -> bytes:
    """The survey's PNG of ``scene``, without a title (which would give the condition away).

    Dollar signs in names are escaped: matplotlib would read ``$...$`` as
    mathtext and fail on a name such as ``$\\foo{$``.
    """
    objs = [replace(o, name=o.name.replace("$", r"\$")) if o.name and "$" in o.name else o for o in scene.objects]
    with _RENDER_LOCK:
        return scene_png(scene.with_objects(objs, scene.relations), title="")


def prepare_survey(db: Database, study: Study, organizer: Callable[[Study], object] | None = None) -> list[str]:
    """Create the survey of every participant who finished their scenes and has none yet.

    ``organizer(study)`` makes an unfitted model with ``fit``/``organize``
    (default :func:`default_organizer`).  Returns the labels of the
    participants whose survey was created.  Raises :class:`~deskorg.errors.InputError`
    naming the participant when their model would have no one else's scenes to
    learn from or refuses them (a deskorg error of the model's: e.g. a condition
    it cannot handle); the surveys created before it are kept (each is one
    transaction).  Any other exception from the model is a bug and propagates.
    """
    with _PREPARE_LOCK:
        return _prepare(db, study, organizer or default_organizer)


def _prepare(db: Database, study: Study, organizer: Callable[[Study], object]) -> list[str]:
    scenes = collected_scenes(db, study)
    done = []
    for p in db.participants(study.id):
        prog = db.progress(p.id)
        if not prog.scenes_complete or prog.survey_total or study.survey_scenes == 0:
            continue
        own = [s for s in scenes if s.person == p.label]
        others = [s for s in scenes if s.person != p.label]
        if not others:
            raise InputError(f"participant {p.label}: the model condition is trained on the other participants' "
                             "scenes, and no other participant has submitted any yet")
        rng = np.random.default_rng([study.seed, p.position, 5])
        chosen = [own[i] for i in sorted(rng.choice(len(own), size=min(study.survey_scenes, len(own)),
                                                    replace=False))]
        try:
            model = organizer(study)
            model.fit(others)
            by_model = model.organize([s.unplaced() for s in chosen])
        except DeskorgError as e:  # the model refusing these scenes: one message naming the participant
            raise InputError(f"participant {p.label}: the model could not organise their scenes "
                             f"({type(e).__name__}: {e})") from e
        model_name = type(model).__name__
        desks = []
        for s, m in zip(chosen, by_model):
            n = int(s.scene.rsplit("-s", 1)[1])
            desks.append((n, "own", "participant", s))
            desks.append((n, "model", model_name, m))
            desks.append((n, "random", "place_uniform", place_uniform(s.unplaced(), rng)))
        order = rng.permutation(len(desks))
        items = []
        for position, i in enumerate(order, start=1):
            n, cond, method, scene = desks[i]
            items.append({"position": position, "n": n, "condition": cond, "method": method,
                          "scene_json": dumps_scene(scene), "png": picture(scene)})
        if db.add_survey(p.id, items):
            done.append(p.label)
    return done
