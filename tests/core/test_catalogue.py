import json

import pytest

from deskorg.core.catalogue import (
    instance,
    is_container,
    is_writing_tool,
    load_catalogue,
)
from deskorg.core.domain import ATTRIBUTES
from deskorg.core.scenefile import SceneFileError


def test_default_catalogue_has_17_complete_objects():
    cat = load_catalogue()
    assert len(cat) == 17
    assert len({o.id for o in cat}) == 17
    for o in cat:
        assert all(o.attribute(a) is not None for a in ATTRIBUTES)
        assert o.w > 0 and o.d > 0
    names = {o.name for o in cat}
    assert {"mouse", "box of paperclips", "cellphone", "eraser cube", "Rubik's cube", "pencil", "pen cup"} <= names
    assert sum(is_container(o) for o in cat) >= 1 and sum(is_writing_tool(o) for o in cat) >= 3


def test_instance_keeps_item_and_flags():
    cup = next(o for o in load_catalogue() if o.id == "pen-cup")
    o = instance(cup, "o3", utility=2)
    assert o.id == "o3" and o.utility == 2 and o.extra["item"] == "pen-cup" and is_container(o)


def test_user_catalogue_errors_name_the_item(tmp_path):
    p = tmp_path / "cat.json"
    p.write_text(json.dumps({"objects": [{"id": "lamp", "color": "purple"}, {"id": "x", "container": "yes",
                                         "color": "red", "shape": "cube", "size": "small", "weight": "light",
                                         "rigidity": "hard", "utility": 3, "w": 0.1, "d": 0.1}]}))
    with pytest.raises(SceneFileError) as e:
        load_catalogue(p)
    text = str(e.value)
    assert "object lamp: color 'purple'" in text
    assert "object x: container 'yes' is not true or false" in text
