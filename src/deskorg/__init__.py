"""deskorg: learn how a person organises their desk, then organise a new desk for them.

The front door (``__all__``) holds what a notebook needs first: scenes (read, write, annotate, simulate,
the bundled study), models (make, save, load, explain), organising (decode, layout), scoring, experiments,
pictures, and the errors to catch.  Each subpackage exports its own public names in its ``__all__``:
:mod:`deskorg.core`, :mod:`deskorg.datasets`, :mod:`deskorg.organize`, :mod:`deskorg.mln`,
:mod:`deskorg.semantic`, :mod:`deskorg.models`, :mod:`deskorg.experiments`, :mod:`deskorg.render`,
:mod:`deskorg.perceive`, :mod:`deskorg.robot`; :mod:`deskorg.errors` holds the error family.  The domain types load with the
package; every other name loads on first use (PEP 562), so ``import deskorg`` stays fast and imports
neither scipy, scikit-learn nor matplotlib, FastAPI, OpenCV or MuJoCo.

The package is layered; imports point one way, from the top of this list down:

``core``         domain types, geometry, annotation, metrics, packing, the scene format, catalogue, files;
                 ``errors`` (the DeskorgError family), ``_version``
``organize``     constraints (sectors, IN fits, realisability), decoding, layouts;
                 ``datasets`` (the bundled study and the data generators);
                 ``semantic`` (object names as MiniLM embeddings, the place learners, TidyBot)
``mln``          the Markov logic engine (on core alone)
``models``       the organizer base, features, forest, random, the desk MLN, registry, persistence, explanations
``experiments``  statistics, evaluation protocols, reports
edges            ``render``, ``perceive`` (photos and haptics), ``robot``, ``web``, ``cli``

Old names (``deskorg.ForestOrganizer``, ``deskorg.simulate``, ``deskorg.haptics``, ...) still work until
deskorg 0.3.0, with a DeprecationWarning naming their new home (CHANGELOG.md lists them).
"""

from ._deprecated import moved as _moved
from .core.domain import Desk, DeskObject, Scene

#: the front door: public name -> the module that defines it, imported on first use
_LAZY = {
    "DeskorgError": "deskorg.errors",
    "InputError": "deskorg.errors",
    "InvalidParameterError": "deskorg.errors",
    "SceneFileError": "deskorg.errors",
    "annotate": "deskorg.core.annotation",
    "decode": "deskorg.organize.decoding",
    "draw_scene": "deskorg.render",
    "explain": "deskorg.models.explanations",
    "layout": "deskorg.organize.layouts",
    "load_model": "deskorg.models.persistence",
    "load_study": "deskorg.datasets.study",
    "make_model": "deskorg.models.registry",
    "read_scenes": "deskorg.core.scenefile",
    "render_scene": "deskorg.render",
    "run_experiment": "deskorg.experiments.run",
    "save_model": "deskorg.models.persistence",
    "score_scenes": "deskorg.core.metrics",
    "simulate_study": "deskorg.datasets.simulate",
    "write_report": "deskorg.experiments.report",
    "write_scenes": "deskorg.core.scenefile",
}

#: names the front door had before 0.2, importable from here for one release (with a DeprecationWarning)
#: -> their home now, where each is public (in that package's ``__all__``)
_MOVED = {
    **{n: "deskorg.core" for n in ("ATTRIBUTES", "COLORS", "DIRECTIONS", "DOMAINS", "MODALITY_ATTRIBUTES",
                                   "MODALITY_SETS", "QUADRANTS", "RELATIONS", "RIGIDITIES", "SHAPES", "SIZES",
                                   "UTILITIES", "WEIGHTS", "RelationProbs", "Relations", "modality_attributes",
                                   "opposite", "parse_modalities", "Problem", "annotate_all", "is_in", "Tally",
                                   "summarize", "load_catalogue", "parse_scenes")},
    **{n: "deskorg.models" for n in ("AnyKForestOrganizer", "ForestOrganizer", "MLNOrganizer", "Organizer",
                                     "RandomOrganizer", "Explanation", "place_uniform")},
    "DecodeResult": "deskorg.organize",
    **{n: "deskorg.errors" for n in ("LayoutError", "PlanError", "UnsupportedConditionError")},
    **{n: "deskorg.datasets" for n in ("POPULATIONS", "Population", "simulate_synthetic", "study_path")},
    **{n: "deskorg.robot" for n in ("Plan", "PlanStep", "Planner", "Pose", "make_plan", "read_plan", "write_plan")},
    **{n: "deskorg.experiments" for n in ("Results", "load_results", "mean_ci", "power_analysis", "welch",
                                          "write_results")},
    **{n: "deskorg.perceive" for n in ("annotate_haptics", "merge_haptics", "read_measurements")},
    "render_compare": "deskorg.render",
}
_old = _moved(__name__, _MOVED)
#: old front-door names that were also renamed (they differed from a class only by case): old -> (home, new)
_RENAMED = {"relations": ("deskorg.core", "annotate_relations"), "tally": ("deskorg.core", "count_correct")}


def __getattr__(name: str):
    from importlib import import_module

    if name == "__version__":
        globals()["__version__"] = v = import_module("deskorg._version").version()
        return v
    if name == "MODEL_NAMES":  # follows the registry, also after a model is registered
        return import_module("deskorg.models.registry").model_names()
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value  # later lookups skip __getattr__
        return value
    if name in _RENAMED:
        import warnings

        home, new = _RENAMED[name]
        from ._deprecated import REMOVED_IN

        warnings.warn(f"deskorg.{name} is now {home}.{new}; the old name goes in deskorg {REMOVED_IN}",
                      DeprecationWarning, stacklevel=2)
        return getattr(import_module(home), new)
    return _old(name)


def __dir__():
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "Desk",
    "DeskObject",
    "DeskorgError",
    "InputError",
    "InvalidParameterError",
    "MODEL_NAMES",
    "Scene",
    "SceneFileError",
    "__version__",
    "annotate",
    "decode",
    "draw_scene",
    "explain",
    "layout",
    "load_model",
    "load_study",
    "make_model",
    "read_scenes",
    "render_scene",
    "run_experiment",
    "save_model",
    "score_scenes",
    "simulate_study",
    "write_report",
    "write_scenes",
]
