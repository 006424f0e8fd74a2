"""Shared fixtures: small scenes built by hand, and the bundled data."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from deskorg.core.domain import Desk, Scene
from tests.helpers import box

# CI draws the same examples every run (a red CI is then a finding anyone can rerun, not luck);
# local runs keep exploring new ones. `.ci/run` sets HYPOTHESIS_PROFILE=ci.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture
def make_box():
    return box


@pytest.fixture
def three_scene() -> Scene:
    """Three objects: a and b in quadrant 1 (a east of b), c in quadrant 3."""
    return Scene(scene="s1", person="p1", desk=Desk(1.6, 0.9),
                 objects=(box("a", 0.5, 0.2), box("b", 0.2, 0.2), box("c", -0.3, -0.2)))
