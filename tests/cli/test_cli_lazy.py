"""The lazy command group: `--help` lists every command without importing them; a command loads only its module."""

from __future__ import annotations

import subprocess
import sys

import click
import pytest

from deskorg.cli import COMMANDS, load_all, main, short_help


def test_the_command_map_matches_the_commands_the_modules_define():
    load_all()
    assert set(main.commands) == set(COMMANDS)
    for name, cmd in main.commands.items():
        module = COMMANDS[name][0]
        assert cmd.callback.__module__ == f"deskorg.cli.{module}", name
        # --help shows the map's text for a command not yet loaded: it must be the command's own
        assert short_help(name, 1000) == cmd.get_short_help_str(1000), name


# The private helper modules (cli._common, cli._numbers) serve every command, so they do not count as loaded.
def _run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout


def test_help_lists_every_command_and_imports_none():
    out = _run("import sys\nfrom deskorg.cli import main\n"
               "try:\n    main(['--help'], prog_name='deskorg')\nexcept SystemExit:\n    pass\n"
               "print(sorted(m for m in sys.modules if m.startswith('deskorg.cli.') and not m.rpartition('.')[2].startswith('_')))\n"
               "print([m for m in ('sklearn', 'scipy', 'matplotlib', 'rich.progress') if m in sys.modules])")
    *text, loaded, heavy = out.strip().splitlines()
    rows = text[text.index("Commands:") + 1:]
    listed = [line.split()[0] for line in rows if not line.startswith("    ")]  # deeper: a wrapped summary
    assert listed == sorted(COMMANDS)
    assert loaded == "[]" and heavy == "[]"
    # every summary whole, wrapped over lines if need be, never cut to "..."
    joined = " ".join(" ".join(line.split()) for line in rows)
    for name, (_, summary) in COMMANDS.items():
        assert " ".join(summary.split()) in joined, name
    assert "..." not in joined


@pytest.mark.slow
def test_a_command_loads_only_its_module(tmp_path):
    ctx = click.Context(main)
    assert main.get_command(ctx, "no-such-command") is None
    out = _run("import sys, click\nfrom deskorg.cli import main\n"
               "main.get_command(click.Context(main), 'annotate')\n"
               "print(sorted(m for m in sys.modules if m.startswith('deskorg.cli.') and not m.rpartition('.')[2].startswith('_')))")
    assert out.strip() == "['deskorg.cli.foundation']"


@pytest.mark.slow
def test_a_loaded_forest_organizes_without_scikit_learn_or_matplotlib(tmp_path):
    from deskorg.core.scenefile import write_scenes
    from deskorg.datasets.study import load_study
    from deskorg.models.persistence import save_model
    from deskorg.models.registry import make_model

    scenes = load_study()[:10]
    save_model(make_model("forest", n_estimators=3).fit(scenes), tmp_path / "f.model")
    write_scenes([scenes[0].unplaced()], tmp_path / "one.jsonl")
    args = ["organize", "--model-file", str(tmp_path / "f.model"), str(tmp_path / "one.jsonl"),
            "-o", str(tmp_path / "out.jsonl")]
    out = _run(f"import sys\nfrom deskorg.cli import main\n"
               f"try:\n    main({args!r}, prog_name='deskorg')\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
               "print([m for m in ('sklearn', 'matplotlib', 'fastapi', 'cv2', 'mujoco') if m in sys.modules])")
    assert out.strip().splitlines()[-1] == "[]"
    assert (tmp_path / "out.jsonl").read_text().count("\n") == 1
