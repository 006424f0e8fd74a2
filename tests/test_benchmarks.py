"""The benchmarks' one convention: a missed target prints ``MISSED:`` and exits 1; every script has --quick."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def test_a_missed_target_prints_missed_and_exits_1(tmp_path):
    script = tmp_path / "bench_fake.py"
    script.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(BENCH)!r})\n"
        "from targets import Targets\n"
        "t = Targets()\n"
        "t.check('fast enough', True, '1 s')\n"
        "t.check('small enough', False, '2 GiB')\n"
        "sys.exit(t.exit_code())\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert out.returncode == 1
    lines = out.stdout.splitlines()
    assert "met: fast enough (1 s)" in lines
    assert "MISSED: small enough (2 GiB)" in lines


def test_all_met_exits_0(capsys):
    sys.path.insert(0, str(BENCH))
    try:
        from targets import Targets
    finally:
        sys.path.remove(str(BENCH))
    t = Targets()
    t.check("a", True)
    assert t.exit_code() == 0
    assert "MISSED" not in capsys.readouterr().out


def _calls(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call):
            f = node.func
            names.add(f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", ""))
    return names


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def test_every_benchmark_follows_the_convention():
    scripts = sorted(BENCH.glob("bench_*.py"))
    assert len(scripts) >= 10
    for s in scripts:
        calls = _calls(s)
        # --quick through the shared helper, the exit status from the shared verdicts
        assert "quick_args" in calls, f"{s.name} takes no --quick (benchmarks/targets.py quick_args)"
        assert "exit_code" in calls, f"{s.name} does not return Targets.exit_code()"
        assert "'MISSED'" not in s.read_text() and '"MISSED"' not in s.read_text(), \
            f"{s.name} prints its own MISSED verdict instead of Targets.check"
        # run.py runs each script as __main__: one whose guard is gone measures nothing and still says "ok"
        # (bench_perceive lost its guard when room() was added after main)
        tree = ast.parse(s.read_text())
        assert any(isinstance(n, ast.If) and "__main__" in ast.unparse(n.test) and "main" in _names(n)
                   for n in tree.body), f"{s.name} has no `if __name__ == \"__main__\"` block calling main()"


def _runner_with(tmp_path, check: str) -> None:
    """run.py and targets.py in ``tmp_path`` with a bench_a.py checking ``check`` (a Python expression)."""
    (tmp_path / "targets.py").write_text((BENCH / "targets.py").read_text())
    (tmp_path / "run.py").write_text((BENCH / "run.py").read_text())
    (tmp_path / "bench_a.py").write_text(
        f"import sys\nfrom targets import Targets\nt = Targets()\nt.check({check})\nsys.exit(t.exit_code())\n")


def test_run_py_passes_quick_and_fails_on_a_miss(tmp_path):
    _runner_with(tmp_path, "'quick given', '--quick' in sys.argv")
    (tmp_path / "bench_b.py").write_text("import sys\nsys.exit(0)\n")
    ok = subprocess.run([sys.executable, str(tmp_path / "run.py"), "--quick"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout
    assert "met: quick given" in ok.stdout and "total" in ok.stdout
    bad = subprocess.run([sys.executable, str(tmp_path / "run.py"), "a"], capture_output=True, text=True)
    assert bad.returncode == 1
    assert "MISSED: quick given" in bad.stdout
    assert any(line.startswith("MISSED: 1 of 1 benchmarks") for line in bad.stdout.splitlines())


def test_run_py_passes_other_flags_to_each_script(tmp_path):
    # `python benchmarks/run.py tidybot --timing-only`: the flag reaches the script, and is not taken for a name
    _runner_with(tmp_path, "'flag given', sys.argv[1:] == ['--quick', '--timing-only']")
    out = subprocess.run([sys.executable, str(tmp_path / "run.py"), "a", "--quick", "--timing-only"],
                         capture_output=True, text=True)
    assert out.returncode == 0 and "met: flag given" in out.stdout, out.stdout + out.stderr


def test_the_tidybot_timing_runs_the_cli_without_the_answers(tmp_path):
    sys.path.insert(0, str(BENCH))
    try:
        import tidybot_timing as tt
    finally:
        sys.path.remove(str(BENCH))
    src = Path(__file__).resolve().parents[1] / "src" / "deskorg" / "data" / "tidybot" / "scenarios.yml"
    one, many, n = tt.write_files(src, tmp_path, 3)
    assert n == 3 and "unseen_placements" not in many.read_text() and "annotator_notes" not in many.read_text()
    big = bytearray(200 << 20)  # a child forked from a large process must not report its parent's RSS
    r = tt.run([sys.executable, "-c", "sum(range(3_000_000)); b = bytearray(50 << 20)"], {})
    assert r.cpu > 0.01 and 50 < r.rss_mb < 150 and r.wall >= r.cpu * 0.9, (r, len(big))
