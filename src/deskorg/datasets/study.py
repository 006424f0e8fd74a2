"""The bundled default data set: 11 simulated participants x 30 scenes x 7 objects.

``data/study.jsonl`` is exactly ``simulate_study(11, 30, 7, seed=STUDY_SEED,
population=STUDY_POPULATION)``; a test regenerates it to keep the two in step.
It is simulated: it shows what the ``study`` population assumes, not evidence for the paper.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..core.domain import Scene
from ..core.reading import split_lines
from ..core.scenefile import parse_scenes

STUDY_FILE = "study.jsonl"
STUDY_SEED = 0
STUDY_POPULATION = "study"
STUDY_SHAPE = {"participants": 11, "scenes": 30, "objects": 7}


def study_path() -> Path:
    """Path of the bundled study data set (a real file inside the installed package)."""
    return Path(str(resources.files("deskorg.data").joinpath(STUDY_FILE)))


def load_study() -> list[Scene]:
    """The bundled study data set, validated."""
    return parse_scenes(split_lines(study_path().read_text(encoding="utf-8")), f"<bundled {STUDY_FILE}>")
