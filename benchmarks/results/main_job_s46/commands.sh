#!/usr/bin/env bash
# Session 46: the main job whole from a fresh clone at 792808d (the defaults of session 44), on this session's
# machine, timed from the clone with the setup included. The files here are copied from its runs/main.
set -euo pipefail
COMMIT=${COMMIT:-792808d}
rm -rf /tmp/fresh_s46 && git clone -q "$(git rev-parse --show-toplevel)" /tmp/fresh_s46
cd /tmp/fresh_s46 && git checkout -q "$COMMIT"
start=$(date +%s); bash run.sh; echo "wall $(( $(date +%s) - start )) s"
md5sum runs/main/detector_base/detector.onnx runs/main/detector/detector.onnx
