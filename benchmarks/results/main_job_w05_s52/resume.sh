#!/usr/bin/env bash
# Session 52: commands.sh's run was stopped once, at 08:47 right after detector_base/ wrote last.pt at step 500
# (10.4 min into that training), because the base detector ran at ~1.1-1.4 steps/s on this session's machine and
# would have met the 45-minute safety cap (--detector-minutes) before its 3000 steps (session 51's same training by
# hand took 29.2 min); a capped run would no longer be the step-budget run that reruns repeat. It was resumed with
# this (a resumed detector run continues exactly from last.pt; caps are not stage settings, so the resume check
# lets them change). It was stopped and resumed a second time right after the step-1000 checkpoint, adding
# --no-eval-escape --teacher-detector-episodes 5 (EVAL_FLAGS) so that the evaluation stage fits the session: those
# rows (each student with the escape reflex, the PPO teacher on the detector's box cut from 50 episodes to 5, the least the flag takes is 1) are left out; every other row is
# the default run's (evaluation flags are not stage settings either).
set -euo pipefail
X=${X:-/tmp/fresh_s52}
cd "$X"
start=$(date +%s)
.venv/bin/gatevision-pipeline --out runs/main --detector-width 0.5 --detector-minutes 90 ${EVAL_FLAGS:-} "$@"
echo "resumed part: wall $(( $(date +%s) - start )) s"
md5sum runs/main/detector_base/detector.onnx runs/main/detector/detector.onnx
