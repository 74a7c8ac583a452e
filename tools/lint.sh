#!/usr/bin/env bash
# Lint the tree with ruff (configuration: ruff.toml; version: requirements/python.txt).
#
#   tools/lint.sh                 check ros2_ws/src, tests, bench and tools (exit 1 on a violation)
#   tools/lint.sh --statistics    the same, counted per rule
#   tools/lint.sh --fix           apply ruff's safe fixes
#   tools/lint.sh --fix FILE...   ... to these files only
#
# Options are passed to `ruff check`; paths given after them replace the default set. `make lint`
# runs it; tests/foundation/test_lint.py runs the same check inside `make test`.
set -euo pipefail
cd "$(dirname "$0")/.."

ruff=.venv/bin/ruff
[ -x "$ruff" ] || ruff=$(command -v ruff) || {
  echo "lint: ruff not found; it is pinned in requirements/python.txt: run make build" >&2
  exit 2
}

opts=() paths=()
for arg in "$@"; do
  if [ ${#paths[@]} -eq 0 ] && [[ "$arg" == -* ]]; then opts+=("$arg"); else paths+=("$arg"); fi
done
[ ${#paths[@]} -gt 0 ] || paths=(ros2_ws/src tests bench tools)
exec "$ruff" check "${opts[@]}" "${paths[@]}"
