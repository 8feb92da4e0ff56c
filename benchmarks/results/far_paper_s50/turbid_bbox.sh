#!/usr/bin/env bash
# Session 50, after turbid.sh: the main job's `bbox` student (its own distill_config.json from session 48's run,
# training seed 0) distilled with turbid.sh's detector in the loop, then the pipeline's episodes (`unity` 100,
# `hard` 50, from seed 100000).
set -euo pipefail
M=${M:-/tmp/fresh_s48/runs/main}
X=${X:-/tmp/s50/turbid}
R=benchmarks/results/far_paper_s50
DET=$X/detector/detector.onnx
[ -f "$X/student_bbox/summary.json" ] || .venv/bin/gatevision-nav distill --config "$M/student_bbox/distill_config.json" \
  --detector "$DET" --out "$X/student_bbox" --no-progress
for START in unity hard; do
  N=100; [ $START = hard ] && N=50
  .venv/bin/gatevision-nav eval --model "$X/student_bbox/best_student.zip" --detector "$DET" --start $START \
    --episodes $N --seed 100000 --out "$X/student_bbox/eval_$START" > /dev/null
  cp "$X"/student_bbox/eval_$START/eval_*.json "$R/turbid_bbox_eval_$START.json"
done
cp "$X/student_bbox/rounds.json" "$R/turbid_bbox_rounds.json"
python3 - "$R" <<'PY'
import json, sys
from pathlib import Path
R = Path(sys.argv[1])
for start in ("unity", "hard"):
    d = json.loads((R / f"turbid_bbox_eval_{start}.json").read_text())
    s = d["summary"]
    print(start, s["episodes"], s["success_rate"], round(s["spl"], 2), s["timeouts"],
          [e["seed"] for e in d["episodes"] if e["outcome"] != "success"])
PY
