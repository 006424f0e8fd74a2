"""`deskorg power`: writes power.json and power.png, progress on stderr, errors name the option."""

from __future__ import annotations

import json

from click.testing import CliRunner

from deskorg.cli import main


def test_power_command_writes_rows_and_plot(tmp_path):
    out = tmp_path / "power"
    r = CliRunner().invoke(main, ["power", "--population", "utility-first", "--participants", "1,2", "--scenes", "4",
                                  "--objects", "4", "--compare", "V:UV", "--simulations", "2", "--param",
                                  "n_estimators=4", "--jobs", "1", "--seed", "3", "-o", str(out)])
    assert r.exit_code == 0, r.output
    data = json.loads((out / "power.json").read_text())
    assert [(row["participants"], row["comparison"]) for row in data["rows"]] == [(1, "V:UV"), (2, "V:UV")]
    # the config records what ran: the given parameter and the study decoder power uses by default
    assert data["config"]["model_params"] == {"n_estimators": 4, "decode": "study"} and data["config"]["seed"] == 3
    assert (out / "power.png").stat().st_size > 0
    assert "power" in r.output and "wrote power.json" in r.output


def test_power_command_errors_are_friendly(tmp_path):
    r = CliRunner().invoke(main, ["power", "--participants", "3,x", "-o", str(tmp_path / "p")])
    assert r.exit_code != 0 and "--participants '3,x'" in r.output
    r = CliRunner().invoke(main, ["power", "--compare", "V", "-o", str(tmp_path / "p")])
    assert r.exit_code != 0 and "comparison 'V'" in r.output
    assert not (tmp_path / "p").exists()
