#!/usr/bin/env bash
# Session 52: the main job whole from a fresh clone with the detector at width 0.5 (`--detector-width 0.5`;
# the default is the `cpu` preset's 0.25), everything else at today's defaults, on this session's machine,
# timed from the clone with the setup included. Compare with session 48's run at width 0.25
# (benchmarks/results/main_job_s48). The files here are copied from its runs/main.
set -euo pipefail
COMMIT=${COMMIT:-4497e97}
X=${X:-/tmp/fresh_s52}
rm -rf "$X" && git clone -q "$(git rev-parse --show-toplevel)" "$X"
cd "$X" && git checkout -q "$COMMIT"
start=$(date +%s); bash run.sh --detector-width 0.5; echo "wall $(( $(date +%s) - start )) s"
md5sum runs/main/detector_base/detector.onnx runs/main/detector/detector.onnx
