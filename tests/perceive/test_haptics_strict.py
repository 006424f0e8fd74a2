"""Issue 16: the haptics CSV reader refuses what it used to drop or crash on."""

from __future__ import annotations

import pytest

from deskorg.core.scenefile import SceneFileError
from deskorg.perceive.haptics import parse_measurements, read_measurements


def _msg(text: str) -> str:
    with pytest.raises(SceneFileError) as e:
        parse_measurements(text, "m.csv")
    return str(e.value)


def test_a_cell_over_the_csv_field_limit_is_a_located_error():
    msg = _msg("id,mass_kg,note\ncup,0.2,ok\npen,0.1," + "x" * 200_000 + "\n")
    assert msg.startswith("m.csv:3: not a readable CSV row") and "field larger than field limit" in msg


def test_extra_cells_and_duplicate_columns_are_errors_not_dropped():
    assert "m.csv:2: row has 3 cells but the header names 2 columns" in _msg("id,mass_kg\ncup,0.2,0.9\n")
    assert "column 'mass_kg' given twice" in _msg("id,mass_kg,mass_kg\ncup,0.2,0.3\n")


def test_bom_and_unreadable_files(tmp_path):
    p = tmp_path / "m.csv"
    p.write_bytes(b"\xef\xbb\xbfid,mass_kg\ncup,0.2\n")
    [m] = read_measurements(p)
    assert m.id == "cup" and m.mass == 0.2
    with pytest.raises(SceneFileError, match="is a directory, expected a .csv measurements file"):
        read_measurements(tmp_path)
