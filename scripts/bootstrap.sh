#!/usr/bin/env bash
# The README's two commands on a fresh Debian 12 machine that has only apt and git:
#   bash scripts/bootstrap.sh demo   installs what is missing (make, compiler, libraries), builds,
#                                    runs the main job on the built-in scene (out/demo/)
#   bash scripts/bootstrap.sh test   the same set-up, then every test (.ci/run calls this)
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
  demo | test) ;;
  *)
    echo "usage: bash scripts/bootstrap.sh demo|test" >&2
    exit 2
    ;;
esac
bash scripts/install-deps.sh
exec make "$1"
