import pytest

from deskorg.core.scenefile import dumps_scene
from deskorg.datasets.simulate import simulate_study
from deskorg.datasets.study import STUDY_POPULATION, STUDY_SEED, STUDY_SHAPE, load_study, study_path


@pytest.mark.slow
def test_bundled_study_is_exactly_the_seeded_simulation():
    bundled = load_study()
    assert len(bundled) == 11 * 30
    regenerated = simulate_study(**STUDY_SHAPE, seed=STUDY_SEED, population=STUDY_POPULATION)
    assert [dumps_scene(s) for s in regenerated] == study_path().read_text(encoding="utf-8").splitlines()
    assert all(s.k == 7 and s.relations is not None for s in bundled)
