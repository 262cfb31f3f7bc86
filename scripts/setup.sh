#!/usr/bin/env bash
# Install prednav and everything it needs into ./.venv (Debian packages for browser tests too).
# Safe to run again. A GPU user: see README "GPU" before running this.
set -euo pipefail
cd "$(dirname "$0")/.."
# The browser tests (tests/browser) drive Debian's Chromium through Playwright; Playwright's own
# browser downloads are never used.
if [ ! -x /usr/bin/chromium ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update && apt-get install -y chromium chromium-driver
fi
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[dev,ray]'
# The DT's NLP is compiled to C once per machine (~10 s, then cached: docs/bench/dt.md); do it now
# rather than in the first trial. Without a C compiler the DT runs uncompiled.
.venv/bin/python -c "from stack.control import DirectTranscription as D; print('DT compiled:', D().compiled)"
echo "prednav installed in $(pwd)/.venv"
