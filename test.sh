#!/usr/bin/env bash
# Set everything up and run the default test suite (slow tests excluded: pytest -m slow runs them).
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup.sh
.venv/bin/python -m pytest -q "$@"
