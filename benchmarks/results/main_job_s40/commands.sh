#!/usr/bin/env bash
# Session 40: the main job with the far fine-tune (PipelineConfig.detector_far_steps 1500, the default
# since f08dde6), from a fresh clone. Run from the repository root of a fresh clone at f08dde6
# (d7c153f and later change resume checks, study scripts and docs, not what the main job computes).
set -euo pipefail
# the main job: 99.9 min on 2 cores in session 40, setup included (runs/main/report.md; this folder
# holds its report, config, detector scores and every evaluation row's summary and outcomes)
bash run.sh --no-progress
# Its detector, runs/main/detector/detector.onnx, came out md5-identical (44530f7d...) to the shipped
# weights/detector_mixed.onnx, session 39's far fine-tune of the same 3-9 m detector (whose files,
# runs/main/detector_base/, match session 38's main job's detector eval for eval). So its scores on
# the ablation's randomized split and the servo on 50 `hard` starts are session 39's, not rerun here:
#   benchmarks/results/far_mixed_s39/commands.sh
md5sum runs/main/detector/detector.onnx weights/detector_mixed.onnx
