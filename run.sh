#!/usr/bin/env bash
# Set everything up and run the main job at the CPU preset, writing everything under runs/main.
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup.sh
.venv/bin/gatevision-pipeline --out runs/main "$@"
