#!/usr/bin/env bash
# Session 50: session 48's main-job detector (M) and the one of main_job.sh here (P: the same run with 4000 paper-look
# far images in its far fine-tune) on the held-out splits, a paper-look 3-16 m split (seed 1), the sim-to-real
# ablation's randomized split and the framed negatives (the splits of benchmarks/results/objneg_s43 made again), each
# at its own saved threshold; the servo's `hard` rows are the two runs' own (eval/servo_detector_box__hard.json).
set -euo pipefail
M=${M:-/tmp/fresh_s48/runs/main}
P=${P:-/tmp/s50/main_fp}
X=${X:-/tmp/s50/splits}
R=benchmarks/results/far_paper_s50
G=.venv/bin/gatevision-datagen
Y=.venv/bin/gatevision-train-yolo
mkdir -p "$X"
[ -f "$X/eval_far_paper/dataset.json" ] || $G --config "$M/dataset_eval_far/dataset.json" --look paper --workers 2 \
  --out "$X/eval_far_paper" --no-progress
[ -f "$X/abl/test_all_on/dataset.json" ] || .venv/bin/python scripts/sim2real_ablation.py --out "$X/abl" --seed 0 \
  --test-seed 1 --variants --reference "$M/detector/detector.onnx"
[ -f "$X/eval_obj/dataset.json" ] || $G --config "$M/dataset_eval/dataset.json" --object-negatives 1.0 --n 1 \
  --test-n 400 --workers 2 --out "$X/eval_obj" --no-progress
.venv/bin/python - "$X" <<'PY'
import json, os, sys
from pathlib import Path
X = Path(sys.argv[1])
src, dst = X / "eval_obj", X / "eval_obj_framed"  # the framed negatives of the object split alone
if not dst.exists():
    for d in ("images/test", "labels/test"):
        (dst / d).mkdir(parents=True)
    for line in open(src / "manifest.jsonl"):
        r = json.loads(line)
        if r["kind"] == "negative_object":
            stem = f"{r['index']:06d}"
            img = next((src / "images/test").glob(stem + ".*"))
            os.link(img, dst / "images/test" / img.name)
            os.link(src / "labels/test" / f"{stem}.txt", dst / "labels/test" / f"{stem}.txt")
    (dst / "data.yaml").write_text("train: images/test\nval: images/test\nnc: 1\nnames: ['gate']\n")
PY
md5sum "$M/detector/detector.onnx" "$P/detector/detector.onnx" | tee "$R/md5.txt"
for TAG in main farpaper shipped; do
  RUN=$M; [ $TAG = farpaper ] && RUN=$P
  DET=$RUN/detector/detector.onnx; [ $TAG = shipped ] && DET=weights/detector.onnx  # its splits: M's
  for S in dataset_eval_paper dataset_eval dataset_eval_far; do
    $Y eval --weights "$DET" --data "$RUN/$S" --json "$R/${TAG}__$S.json" > /dev/null
  done
  $Y eval --weights "$DET" --data "$X/eval_far_paper" --json "$R/${TAG}__eval_far_paper.json" > /dev/null
  $Y eval --weights "$DET" --data "$X/abl/test_all_on" --json "$R/${TAG}__randomized.json" > /dev/null
  $Y eval --weights "$DET" --data "$X/eval_obj_framed" --json "$R/${TAG}__framed.json" > /dev/null
  if [ $TAG = shipped ]; then  # no run of its own: the pipeline's servo row, by hand (the same 50 episodes)
    [ -f "$R/servo_hard_$TAG.json" ] || { .venv/bin/gatevision-nav eval --policy servo --features bbox --detector "$DET" \
      --start hard --episodes 50 --seed 100000 --out "$X/servo_hard_shipped" > /dev/null &&
      cp "$X"/servo_hard_shipped/eval_*.json "$R/servo_hard_$TAG.json"; }
  else
    python3 -c "import json,sys; d=json.load(open(sys.argv[1])); d.pop('key', None); [e.pop(k, None) for e in d['episodes'] for k in ('path', 'velocity')]; json.dump(d, open(sys.argv[2], 'w'), indent=1)" \
      "$RUN/eval/servo_detector_box__hard.json" "$R/servo_hard_$TAG.json"
  fi
done
python3 "$R/table.py"
