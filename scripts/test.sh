#!/usr/bin/env bash
# The project's test command: lint, layer contracts, type check, the test suite (slow tests
# excluded; run them with: .venv/bin/pytest -m slow), then two slow ones that guard promises: the
# wheel test (`pip install .` outside a checkout) and the 5,000-case schemathesis run (no 5xx).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/ruff check --no-cache stack server tests scripts  # a stale cache hid an import-order change
.venv/bin/lint-imports
.venv/bin/mypy
.venv/bin/pytest -q "$@"
.venv/bin/pytest -q -m slow tests/test_wheel_install.py tests/server/test_fuzz.py  # wheel install; 5,000 fuzz cases
