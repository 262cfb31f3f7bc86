#!/usr/bin/env bash
# The project's test command: lint, layer contracts, type check, the test suite (slow tests
# excluded; run them with: .venv/bin/pytest -m slow), then the wheel test (slow, but it is the
# only check that `pip install .` outside a checkout works, so it always runs here).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/ruff check stack server tests scripts
.venv/bin/lint-imports
.venv/bin/mypy
.venv/bin/pytest -q "$@"
.venv/bin/pytest -q -m slow tests/test_wheel_install.py
