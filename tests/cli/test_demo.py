"""End to end: run `deskorg demo` as a user would, in a subprocess."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest


def deskorg_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("deskorg")
    return [str(exe)] if exe.exists() else [shutil.which("deskorg") or "deskorg"]


@pytest.mark.slow
def test_demo_quick_writes_data_summary_and_pictures(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run([*deskorg_cmd(), "demo", "--quick", "-o", str(out), "--seed", "1"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenes"] == summary["annotated"] > 0
    assert len(summary["persons"]) == 4
    assert (out / "summary.md").read_text().startswith("# deskorg demo")
    pngs = list((out / "scenes").glob("*.png"))
    assert len(pngs) == 5 and all(p.read_bytes()[:4] == b"\x89PNG" for p in pngs)
    assert sum(1 for _ in (out / "data.jsonl").open()) == summary["scenes"]
    results = json.loads((out / "evaluation" / "results.json").read_text())
    pooled = {(a["protocol"], a["model"], a["modalities"]): a["accuracy"] for a in results["aggregates"]
              if a["person"] is None}
    for protocol in ("tailored", "generalized"):
        for mods in ("V", "HV", "HUV"):
            assert 0 <= pooled[(protocol, "random", mods)] <= 1
            # a model that learns beats random placement on its own people's desks
        assert pooled[("tailored", "forest", "HUV")] > pooled[("tailored", "random", "HUV")]
    for name in ("report.md", "report.html", "results.csv"):
        assert (out / "evaluation" / name).stat().st_size > 0
    for name in ("truth", "forest", "random"):
        assert sum(1 for _ in (out / "organized" / f"{name}.jsonl").open()) == 4  # one held-out scene per person
    assert (out / "organized" / "compare.png").read_bytes()[:4] == b"\x89PNG"
    # the results on stdout (status lines stay on stderr) and as the headline table of summary.md
    forest = pooled[("tailored", "forest", "HUV")]
    assert "| tailored | forest | " in r.stdout and f"{forest:.1%}" in r.stdout and "1/4" not in r.stdout
    md = (out / "summary.md").read_text()
    assert "## Results" in md and "| protocol | model | V | HV | HUV |" in md
    assert md.index("## Results") < md.index("The simulated study data")
    row = next(line for line in md.splitlines() if line.startswith("| tailored | forest |"))
    assert f"{forest:.1%} [" in row
