"""The ``deskorg`` command line.  Only this package imports click and rich.

Each topic lives in its own module that adds commands to :data:`main`.  The
group is lazy: :data:`COMMANDS` maps every command to its module and its short
help, so ``deskorg --help`` imports no topic module and ``deskorg organize``
imports only ``cli.organize`` (and what it needs).  A new command needs one
line in :data:`COMMANDS`; ``tests/cli/test_cli_lazy.py`` checks that the map
matches the commands the modules define.
"""

from __future__ import annotations

import importlib

import click

#: command name -> (topic module in this package, short help shown by ``deskorg --help``)
COMMANDS: dict[str, tuple[str, str]] = {
    "annotate": ("foundation", "Add spatial relations (quadrants and pairwise directions) to placed SCENES."),
    "demo": ("demo", "Run the study end to end on the bundled data and write everything to a directory."),
    "evaluate": ("evaluate", "Evaluate models on DATA (scenes with relations, or placed scenes) under the study's protocols."),
    "explain": ("mln", "List the strongest reasons of a trained MODEL: formulas with the largest weights (mln) "
                       "or the most used features (forests), each with a plain sentence."),
    "haptics": ("perceive", "Add rigidity and weight from MEASUREMENTS (CSV: stiffness, mass, light/heavy "
                            "judgments)."),
    "mln": ("mln", "Markov logic networks: the desk MLN, learning and querying .mln/.db files, pracmln export."),
    "organize": ("organize", "Organize the scenes in OBJECTS: write them placed (x, y) with their relations."),
    "perceive": ("perceive", "Read an overhead PHOTO of a desk into a scene: colour, shape, size and position of "
                             "every object."),
    "place": ("tidy", "Put every object of the scenes in OBJECTS in one of their named places, learned from "
                      "TRAIN."),
    "plan": ("robot", "Plan the pick-and-place steps that take the CURRENT desk to the GOAL (docs/plan.md)."),
    "power": ("power", "Power of a study design: simulate it many times, test each comparison, count detections."),
    "render": ("foundation", "Draw scenes top-down: one PNG per scene, or several FILES side by side with "
                             "--compare."),
    "simulate": ("foundation", "Generate data sets: the study's synthetic scenes, simulated study participants, or a desk photo."),
    "simulate-robot": ("robot", "Execute PLAN.json in a MuJoCo physics scene and report where every object ended "
                                "up."),
    "study": ("study", "Run a study in the browser: collect organized desks and satisfaction ratings "
                       "(docs/study-app.md)."),
    "tidy": ("tidy", "Place every unseen object of the scenarios in FILE (YAML, the TidyBot schema) and write the "
                     "predictions."),
    "train": ("organize", "Learn how a person (or everyone) organizes a desk from placed scenes in DATA."),
}


def short_help(name: str, limit: int = 45) -> str:
    """The short help ``--help`` shows for ``name``, from :data:`COMMANDS` (click's own shortening)."""
    return click.Command(name, help=COMMANDS[name][1]).get_short_help_str(limit)


#: set by ``-q/--quiet`` (on ``deskorg`` or on a long command): no progress bars and no status lines
QUIET = {"on": False}


def set_quiet(ctx, param, value):
    """A command's ``-q``: quiet from here on (here, not in ``_common``, so that ``deskorg --help`` loads no rich)."""
    if value:
        QUIET["on"] = True
    return value


def _group_quiet(ctx, param, value):
    QUIET["on"] = bool(value)  # each invocation starts from its own -q (tests run many in one process)
    return value


_QUIET_HELP = "No progress bars or status lines on stderr (errors and warnings still show)."


def _with_quiet(cmd: click.Command) -> click.Command:
    """``cmd`` (and, for a group, each of its commands) with ``-q/--quiet`` among its options: one option,
    accepted before the command (``deskorg -q train``) and after it (``deskorg train -q``) alike."""
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            _with_quiet(sub)
    elif not any(p.name == "quiet" for p in cmd.params):
        cmd.params.append(click.Option(["-q", "--quiet"], is_flag=True, expose_value=False, is_eager=True,
                                       callback=set_quiet, help=_QUIET_HELP))
    return cmd


class LazyGroup(click.Group):
    """A click group that imports a command's module only when that command is looked up."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(COMMANDS) | set(self.commands))

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in self.commands and name in COMMANDS:
            importlib.import_module(f"{__name__}.{COMMANDS[name][0]}")  # its decorators register it on main
        cmd = self.commands.get(name)
        if cmd is None:
            return None
        from ._numbers import plain_number_options

        return plain_number_options(_with_quiet(cmd))

    def resolve_command(self, ctx: click.Context, args: list[str]):
        name = args[0] if args else ""
        if args and self.get_command(ctx, name) is None and not name.startswith("-"):
            import difflib

            close = difflib.get_close_matches(name, self.list_commands(ctx), n=3, cutoff=0.6)
            if close:
                ctx.fail(f"No such command {name!r}. Did you mean {' or '.join(repr(c) for c in close)}?")
        return super().resolve_command(ctx, args)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # as click's, but each summary whole (wrapped, never cut to "..."), and a command not yet loaded
        # takes its summary from COMMANDS
        names = self.list_commands(ctx)
        if not names:
            return
        rows = []
        for name in names:
            cmd = self.commands.get(name)
            if cmd is not None:
                if cmd.hidden:
                    continue
                rows.append((name, cmd.get_short_help_str(10_000)))
            else:
                rows.append((name, short_help(name, 10_000)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        """As click's, but every error in one style, as deskorg's own: ``error: MESSAGE`` on stderr, then
        where to look (``see 'deskorg CMD --help'``), exit status 2 (``Aborted!`` and 1 for Ctrl-C)."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        import sys

        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.UsageError as e:
            hint = f" (see '{e.ctx.command_path} --help')" if e.ctx is not None else ""
            click.echo(f"error: {e.format_message()}{hint}", err=True)
            sys.exit(e.exit_code)
        except click.ClickException as e:
            click.echo(f"error: {e.format_message()}", err=True)
            sys.exit(e.exit_code)
        except click.Abort:
            click.echo("Aborted!", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="deskorg", prog_name="deskorg")
@click.option("-q", "--quiet", is_flag=True, expose_value=False, is_eager=True, callback=_group_quiet,
              help=_QUIET_HELP)
def main() -> None:
    """deskorg: learn how a person organizes their desk, then organize a new desk for them.

    Scenes are JSON Lines files (docs/format.md). Start with `deskorg demo -o demo-out`.
    """


def load_all() -> None:
    """Import every topic module (for tools that want :attr:`main.commands` filled in)."""
    for module in sorted({m for m, _ in COMMANDS.values()}):
        importlib.import_module(f"{__name__}.{module}")
