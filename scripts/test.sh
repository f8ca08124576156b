#!/usr/bin/env bash
# Set up .venv with the test extras and run the whole test suite (lint, format, types, tests).
#   scripts/test.sh            default suite (slow tests excluded)
#   scripts/test.sh --all      default suite, then the slow tests
#   scripts/test.sh -- ARGS    pass ARGS to pytest instead
set -euo pipefail
EXTRAS="[test]"
source "$(dirname "$0")/_venv.sh"
all=0
if [ "${1:-}" = "--all" ]; then all=1; shift; fi
if [ "${1:-}" = "--" ]; then shift; exec .venv/bin/python -m pytest "$@"; fi
echo "== ruff" >&2
.venv/bin/ruff check .
.venv/bin/ruff format --check .
echo "== mypy (pure core)" >&2
.venv/bin/mypy
echo "== pytest" >&2
.venv/bin/python -m pytest -m "not slow" -q "$@"
if [ "$all" = 1 ]; then
    echo "== pytest (slow)" >&2
    set +e
    .venv/bin/python -m pytest -m slow -q "$@"
    rc=$?
    set -e
    # exit code 5 = no slow test collected: not a failure
    if [ "$rc" -ne 0 ] && [ "$rc" -ne 5 ]; then exit "$rc"; fi
fi
