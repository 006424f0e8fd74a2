import math

from hypothesis import given
from hypothesis import strategies as st

from deskorg.core.domain import DeskObject, opposite
from deskorg.core.geometry import area, centre, direction, overlap_area, quadrant

coord = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


def test_quadrant_definition_including_axes():
    assert quadrant(0.1, 0.1) == 1
    assert quadrant(-0.1, 0.1) == 2
    assert quadrant(-0.1, -0.1) == 3
    assert quadrant(0.1, -0.1) == 4
    assert quadrant(0.0, 0.0) == 1  # x >= 0 and y >= 0
    assert quadrant(-0.1, 0.0) == 2
    assert quadrant(0.0, -0.1) == 4


def test_direction_sectors_and_boundaries():
    assert direction(1, 0) == "E"
    assert direction(0, 1) == "N"
    assert direction(-1, 0) == "W"
    assert direction(0, -1) == "S"
    assert direction(1, 1) == "NE"
    assert direction(-1, -1) == "SW"
    # E covers (-22.5, 22.5]: the upper boundary belongs to E, the lower one to SE
    t = math.tan(math.radians(22.5))
    assert direction(1, t * 0.999) == "E"
    assert direction(1, t * 1.001) == "NE"
    assert direction(1, -t * 1.001) == "SE"
    assert direction(0, 0) is None


@given(coord, coord)
def test_direction_of_negated_offset_is_opposite(dx, dy):
    d = direction(dx, dy)
    if d is None:
        assert dx == 0 and dy == 0
    else:
        assert direction(-dx, -dy) == opposite(d)


@given(coord, coord, st.floats(0.1, 5), st.floats(0.1, 5))
def test_direction_is_scale_invariant(dx, dy, s, _):
    d = direction(dx, dy)
    if d is not None and abs(dx) > 1e-6 and abs(dy) > 1e-6:
        assert direction(dx * s, dy * s) is not None  # a non-zero offset has a direction at every scale
        # away from boundaries, scaling never changes the sector
        ang = math.degrees(math.atan2(dy, dx)) % 45
        if 1 < abs(ang - 22.5) < 21:
            assert direction(dx * s, dy * s) == d


def test_box_and_polygon_areas_agree():
    b = DeskObject(id="b", x=0.0, y=0.0, w=0.2, d=0.1)
    p = DeskObject(id="p", polygon=((-0.1, -0.05), (0.1, -0.05), (0.1, 0.05), (-0.1, 0.05)))
    assert math.isclose(area(b), 0.02)
    assert math.isclose(area(p), 0.02)
    assert math.isclose(overlap_area(b, p), 0.02)
    assert centre(p) == (0.0, 0.0)


def test_overlap_of_disjoint_and_touching_boxes_is_zero():
    a = DeskObject(id="a", x=0.0, y=0.0, w=0.2, d=0.2)
    b = DeskObject(id="b", x=0.2, y=0.0, w=0.2, d=0.2)  # touching edge
    c = DeskObject(id="c", x=1.0, y=1.0, w=0.2, d=0.2)
    assert overlap_area(a, b) == 0.0
    assert overlap_area(a, c) == 0.0
    d = DeskObject(id="d", x=0.1, y=0.0, w=0.2, d=0.2)
    assert math.isclose(overlap_area(a, d), 0.02)
