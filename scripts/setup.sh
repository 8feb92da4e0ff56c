#!/usr/bin/env bash
# Create .venv (if missing) and install gatevision with its test extras. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip 2>&1 | grep -v "WARNING: Location" || true
# torch/torchvision first, pinned to the builds this machine's pip serves from local files
.venv/bin/python -m pip install -q "torch==2.14.1" "torchvision==0.29.1" 2>&1 | grep -v "WARNING: Location" || true
.venv/bin/python -m pip install -q -e ".[test]" 2>&1 | grep -v "WARNING: Location" || true
.venv/bin/python -c "import gatevision, torch, pybullet, jerlov, onnxruntime, stable_baselines3" 2>/dev/null \
  || { echo "setup failed: gatevision or a dependency does not import" >&2; exit 1; }
