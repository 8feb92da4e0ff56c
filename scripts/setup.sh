#!/usr/bin/env bash
# Create .venv (if missing) and install gatevision with its test extras. Idempotent; the pip
# output goes to .venv/setup.log and is shown only when something fails.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
log=.venv/setup.log
{
  .venv/bin/python -m pip install --upgrade pip
  # torch first, pinned to the build this machine's pip serves from local files (torchvision is not used)
  .venv/bin/python -m pip install "torch==2.14.1"
  .venv/bin/python -m pip install -e ".[test]"
} >"$log" 2>&1 || { grep -v "WARNING: Location" "$log" | tail -40 >&2; echo "setup failed (full log: $log)" >&2; exit 1; }
.venv/bin/python -c "import gatevision, torch, pybullet, jerlov, onnxruntime, stable_baselines3, sb3_contrib" \
  || { echo "setup failed: gatevision or a dependency does not import" >&2; exit 1; }
echo "environment ready: .venv ($(.venv/bin/python -c 'import torch; print("torch", torch.__version__)'))"
