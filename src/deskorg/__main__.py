"""`python -m deskorg` runs the command line."""

from deskorg.cli import main

main()
