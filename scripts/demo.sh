#!/usr/bin/env bash
# Set up deskorg on a fresh machine (Python 3.11+, the package registries) and run the main job on the bundled
# data.  Installs the versions pinned in requirements/ci.txt (`--latest` first: today's newest releases, as
# scripts/install.sh says).  Other arguments go to `deskorg demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
latest=()
if [ "${1:-}" = "--latest" ]; then latest=(--latest); shift; fi
bash scripts/install.sh "${latest[@]}" semantic
exec .venv/bin/deskorg demo -o demo-out "$@"   # a later -o wins
