"""deskorg: learn how a person organises their desk, then organise a new desk for them.

The public API is listed in ``__all__``; everything else is internal.  The
domain types load with the package; every other public name loads on first use
(PEP 562), so ``import deskorg`` stays fast and imports neither scikit-learn
nor matplotlib, FastAPI, OpenCV or MuJoCo.

The package is layered; imports point one way, from the top of this list down:

``core``         domain types, geometry, annotation, metrics, packing, the scene format, catalogue, files;
                 ``errors`` (the DeskorgError family)
``organize``     constraints (sectors, IN fits, realisability), decoding, layouts; ``simulate`` (data generators)
``models``       the organizer base, features, forest, random, registry, persistence, explanations
``mln``          the Markov logic engine and the desk MLN organizer
``experiments``  statistics, evaluation protocols, reports
edges            ``render``, ``haptics``, ``perceive``, ``robot``, ``web``, ``cli``
"""

from importlib import import_module as _import_module

from .core.domain import (
    ATTRIBUTES,
    COLORS,
    DIRECTIONS,
    DOMAINS,
    MODALITY_ATTRIBUTES,
    MODALITY_SETS,
    QUADRANTS,
    RELATIONS,
    RIGIDITIES,
    SHAPES,
    SIZES,
    UTILITIES,
    WEIGHTS,
    Desk,
    DeskObject,
    RelationProbs,
    Relations,
    Scene,
    modality_attributes,
    opposite,
    parse_modalities,
)

#: public name -> the module that defines it, imported on first use
_LAZY = {
    "AnyKForestOrganizer": "deskorg.models.forest",
    "DecodeResult": "deskorg.organize.decoding",
    "DeskorgError": "deskorg.errors",
    "Explanation": "deskorg.models.explanations",
    "ForestOrganizer": "deskorg.models.forest",
    "LayoutError": "deskorg.errors",
    "MLNOrganizer": "deskorg.models.mln",
    "Organizer": "deskorg.models.base",
    "POPULATIONS": "deskorg.simulate",
    "Plan": "deskorg.robot.planner",
    "PlanError": "deskorg.errors",
    "PlanStep": "deskorg.robot.planner",
    "Planner": "deskorg.robot.planner",
    "Population": "deskorg.simulate",
    "Pose": "deskorg.robot.poses",
    "Problem": "deskorg.core.scenefile",
    "RandomOrganizer": "deskorg.models.random",
    "Results": "deskorg.experiments.run",
    "SceneFileError": "deskorg.errors",
    "Tally": "deskorg.core.metrics",
    "UnsupportedConditionError": "deskorg.errors",
    "annotate": "deskorg.core.annotation",
    "annotate_all": "deskorg.core.annotation",
    "annotate_haptics": "deskorg.haptics",
    "decode": "deskorg.organize.decoding",
    "explain": "deskorg.models.explanations",
    "is_in": "deskorg.core.annotation",
    "layout": "deskorg.organize.layouts",
    "load_catalogue": "deskorg.core.catalogue",
    "load_model": "deskorg.models.persistence",
    "load_results": "deskorg.experiments.run",
    "load_study": "deskorg.core.datasets",
    "make_model": "deskorg.models.registry",
    "make_plan": "deskorg.robot.planner",
    "mean_ci": "deskorg.experiments.stats",
    "merge_haptics": "deskorg.haptics",
    "parse_scenes": "deskorg.core.scenefile",
    "place_uniform": "deskorg.models.random",
    "power_analysis": "deskorg.experiments.power",
    "read_measurements": "deskorg.haptics",
    "read_plan": "deskorg.robot.planfile",
    "read_scenes": "deskorg.core.scenefile",
    "relations": "deskorg.core.annotation",
    "render_compare": "deskorg.render",
    "render_scene": "deskorg.render",
    "run_experiment": "deskorg.experiments.run",
    "save_model": "deskorg.models.persistence",
    "score_scenes": "deskorg.core.metrics",
    "simulate_study": "deskorg.simulate",
    "simulate_synthetic": "deskorg.simulate",
    "study_path": "deskorg.core.datasets",
    "summarize": "deskorg.core.describe",
    "tally": "deskorg.core.metrics",
    "welch": "deskorg.experiments.stats",
    "write_plan": "deskorg.robot.planfile",
    "write_report": "deskorg.experiments.report",
    "write_results": "deskorg.experiments.run",
    "write_scenes": "deskorg.core.scenefile",
}


def __getattr__(name: str):
    if name == "__version__":
        globals()["__version__"] = v = _import_module("deskorg._version").version()
        return v
    if name == "MODEL_NAMES":  # follows the registry, also after a model is registered
        return _import_module("deskorg.models.registry").model_names()
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'deskorg' has no attribute {name!r}") from None
    value = getattr(_import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "ATTRIBUTES",
    "AnyKForestOrganizer",
    "COLORS",
    "DIRECTIONS",
    "DOMAINS",
    "DecodeResult",
    "Desk",
    "DeskObject",
    "DeskorgError",
    "Explanation",
    "ForestOrganizer",
    "LayoutError",
    "MLNOrganizer",
    "MODALITY_ATTRIBUTES",
    "MODALITY_SETS",
    "MODEL_NAMES",
    "Organizer",
    "POPULATIONS",
    "Plan",
    "PlanError",
    "PlanStep",
    "Planner",
    "Population",
    "Pose",
    "Problem",
    "QUADRANTS",
    "RELATIONS",
    "RIGIDITIES",
    "RandomOrganizer",
    "RelationProbs",
    "Relations",
    "Results",
    "SHAPES",
    "SIZES",
    "Scene",
    "SceneFileError",
    "Tally",
    "UTILITIES",
    "UnsupportedConditionError",
    "WEIGHTS",
    "__version__",
    "annotate",
    "annotate_all",
    "annotate_haptics",
    "decode",
    "explain",
    "is_in",
    "layout",
    "load_catalogue",
    "load_model",
    "load_results",
    "load_study",
    "make_model",
    "make_plan",
    "mean_ci",
    "merge_haptics",
    "modality_attributes",
    "opposite",
    "parse_modalities",
    "parse_scenes",
    "place_uniform",
    "power_analysis",
    "read_measurements",
    "read_plan",
    "read_scenes",
    "relations",
    "render_compare",
    "render_scene",
    "run_experiment",
    "save_model",
    "score_scenes",
    "simulate_study",
    "simulate_synthetic",
    "study_path",
    "summarize",
    "tally",
    "welch",
    "write_plan",
    "write_report",
    "write_results",
    "write_scenes",
]
