#!/usr/bin/env bash
# Session 48: the main job whole from a fresh clone at 72840a7 (the defaults of session 47: the students are
# distilled with episode loss weighting), on this session's machine, timed from the clone with the setup
# included. The files here are copied from its runs/main.
set -euo pipefail
COMMIT=${COMMIT:-72840a7}
rm -rf /tmp/fresh_s48 && git clone -q "$(git rev-parse --show-toplevel)" /tmp/fresh_s48
cd /tmp/fresh_s48 && git checkout -q "$COMMIT"
start=$(date +%s); bash run.sh; echo "wall $(( $(date +%s) - start )) s"
md5sum runs/main/detector_base/detector.onnx runs/main/detector/detector.onnx
