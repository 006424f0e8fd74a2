"""The ``deskorg`` command line.  Only this package imports click and rich.

Each topic lives in its own module that adds commands to :data:`main`; the
list at the bottom registers them.
"""

from __future__ import annotations

import importlib
from importlib.metadata import version

import click


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(version("deskorg"), prog_name="deskorg")
def main() -> None:
    """deskorg: learn how a person organises their desk, then organise a new desk for them.

    Scenes are JSON Lines files (docs/format.md). Start with `deskorg demo`.
    """


# Topic modules register their commands on import.
for _name in ("foundation", "demo", "evaluate", "organize", "robot", "study", "perceive", "mln", "power"):
    importlib.import_module(f"{__name__}.{_name}")
