"""End to end: run `deskorg demo` as a user would, in a subprocess."""

import json
import shutil
import subprocess
import sys
from pathlib import Path


def deskorg_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("deskorg")
    return [str(exe)] if exe.exists() else [shutil.which("deskorg") or "deskorg"]


def test_demo_quick_writes_data_summary_and_pictures(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run([*deskorg_cmd(), "demo", "--quick", "-o", str(out), "--seed", "1"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenes"] == summary["annotated"] > 0
    assert len(summary["persons"]) == 11
    assert (out / "summary.md").read_text().startswith("# deskorg demo")
    pngs = list((out / "scenes").glob("*.png"))
    assert len(pngs) == 5 and all(p.read_bytes()[:4] == b"\x89PNG" for p in pngs)
    assert sum(1 for _ in (out / "data.jsonl").open()) == summary["scenes"]
