"""deskorg: learn how a person organises their desk, then organise a new desk for them.

The public API is listed in ``__all__``; everything else is internal.
"""

from importlib.metadata import PackageNotFoundError as _PackageNotFoundError
from importlib.metadata import version as _version

from .annotate import annotate, annotate_all, is_in, relations
from .baseline import RandomOrganizer, place_uniform
from .catalogue import load_catalogue
from .datasets import load_study, study_path
from .decode import DecodeResult, decode
from .describe import summarize
from .domain import (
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
from .evaluate import Results, load_results, run_experiment, write_results
from .explain import Explanation, explain
from .forest import AnyKForestOrganizer, ForestOrganizer
from .haptics import annotate_haptics, merge_haptics, read_measurements
from .layout import LayoutError, layout
from .metrics import Tally, score_scenes, tally
from .mln import MLNOrganizer
from .models import MODEL_NAMES, load_model, make_model, save_model
from .plan import Plan, PlanError, PlanStep, Pose, make_plan, read_plan, write_plan
from .render import render_compare, render_scene
from .report import write_report
from .scenefile import Problem, SceneFileError, parse_scenes, read_scenes, write_scenes
from .simulate import simulate_study, simulate_synthetic
from .stats import mean_ci, welch

try:
    __version__ = _version("deskorg")
except _PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0"

__all__ = [
    "ATTRIBUTES",
    "AnyKForestOrganizer",
    "COLORS",
    "DIRECTIONS",
    "DOMAINS",
    "DecodeResult",
    "Desk",
    "DeskObject",
    "Explanation",
    "ForestOrganizer",
    "LayoutError",
    "MLNOrganizer",
    "MODALITY_ATTRIBUTES",
    "MODALITY_SETS",
    "MODEL_NAMES",
    "Plan",
    "PlanError",
    "PlanStep",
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
