"""deskorg: learn how a person organises their desk, then organise a new desk for them.

The public API is listed in ``__all__``; everything else is internal.
"""

from importlib.metadata import PackageNotFoundError as _PackageNotFoundError
from importlib.metadata import version as _version

from .annotate import annotate, annotate_all, is_in, relations
from .catalogue import load_catalogue
from .datasets import load_study, study_path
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
from .metrics import Tally, score_scenes, tally
from .render import render_compare, render_scene
from .scenefile import Problem, SceneFileError, parse_scenes, read_scenes, write_scenes
from .simulate import simulate_study, simulate_synthetic

try:
    __version__ = _version("deskorg")
except _PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0"

__all__ = [
    "ATTRIBUTES",
    "COLORS",
    "DIRECTIONS",
    "DOMAINS",
    "Desk",
    "DeskObject",
    "MODALITY_ATTRIBUTES",
    "MODALITY_SETS",
    "Problem",
    "QUADRANTS",
    "RELATIONS",
    "RIGIDITIES",
    "RelationProbs",
    "Relations",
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
    "is_in",
    "load_catalogue",
    "load_study",
    "modality_attributes",
    "opposite",
    "parse_modalities",
    "parse_scenes",
    "read_scenes",
    "relations",
    "render_compare",
    "render_scene",
    "score_scenes",
    "simulate_study",
    "simulate_synthetic",
    "study_path",
    "summarize",
    "tally",
    "write_scenes",
]
