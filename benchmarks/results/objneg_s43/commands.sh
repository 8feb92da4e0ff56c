#!/usr/bin/env bash
# Session 43 (issue 9): negatives framed on the pool's other objects (`gatevision-datagen --object-negatives`).
# 1. A test split of the main job's mixed look at seed 1 (runs/main_s42/dataset_eval's config) with every 'gate
#    removed' negative re-aimed at another object: 200 positives, 100 'gate away' negatives and 100 framed ones (the
#    positives and away negatives are the dataset_eval images byte for byte: the share draws from its own stream).
# 2. The main job's last fine-tune again (session 42's: 500 steps at 1e-4 from runs/main_s42/detector_far/best.pt,
#    seed 0, the same checkpoints and selection split: the far seed-2 test split), its training images the same 8000 plus 2000 of the main job's look
#    at seed 5 with object negatives (500 framed).
# 3. Both detectors (runs/main_s42/detector = weights/detector_mixed.onnx, and the new one) on the framed negatives,
#    the whole object split and the held-out splits of threshold_s43.
set -euo pipefail
M=${M:-runs/main_s42}
ABL=${ABL:-/tmp/s42/abl/test_all_on}
OUT=${OUT:-runs/objneg_s43}
R=benchmarks/results/objneg_s43
Y=.venv/bin/gatevision-train-yolo
G=.venv/bin/gatevision-datagen
mkdir -p "$OUT"
[ -f "$OUT/eval_obj/dataset.json" ] && [ "$(ls $OUT/eval_obj/images/test | wc -l)" = 400 ] || \
  $G --config "$M/dataset_eval/dataset.json" --object-negatives 1.0 --n 1 --test-n 400 --workers 2 --out "$OUT/eval_obj" --no-progress
[ "$(ls $OUT/dataset_obj/images/train 2>/dev/null | wc -l)" = 2000 ] || \
  $G --config "$M/dataset/dataset.json" --object-negatives 1.0 --seed 5 --n 2000 --test-n 0 --workers 2 --out "$OUT/dataset_obj" --no-progress
.venv/bin/python - "$M" "$OUT" <<'PY'
import json, os, sys
from pathlib import Path
from gatevision.pipeline import combine_datasets
M, OUT = Path(sys.argv[1]), Path(sys.argv[2])
# the framed negatives of the test split alone (hard links), a YOLO folder
src, dst = OUT / "eval_obj", OUT / "eval_obj_framed"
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
if not (OUT / "dataset_polish_obj").exists():
    print(combine_datasets(OUT / "dataset_polish_obj", train=[("near", M / "dataset"), ("far", M / "dataset_far"),
                                                            ("obj", OUT / "dataset_obj")],
                           test=[("far", M / "dataset_far")]))  # as the pipeline: the far seed-2 test split
PY
# the README's preview: the first 16 framed negatives of the test split
.venv/bin/python -c "from gatevision.datagen.preview import write_preview; write_preview('$OUT/eval_obj_framed', \
'docs/object_negatives_preview.png', split='test', count=16)"
# same config as the main job's last fine-tune, other training images; the same selection split
[ -f "$OUT/polish_obj/best.pt" ] || $Y --config "$M/detector/train_config.json" --data "$OUT/dataset_polish_obj" \
  --eval-data "$M/dataset_combined" --out "$OUT/polish_obj" --no-progress
[ -f "$OUT/polish_obj/detector.onnx" ] || .venv/bin/gatevision-export-onnx --weights "$OUT/polish_obj/best.pt" \
  --out "$OUT/polish_obj/detector.onnx" > /dev/null
for TAG in main obj; do
  DET=$M/detector/detector.onnx; [ $TAG = obj ] && DET=$OUT/polish_obj/detector.onnx
  $Y eval --weights "$DET" --data "$OUT/eval_obj_framed" --json "$R/${TAG}__framed.json" > /dev/null
  $Y eval --weights "$DET" --data "$OUT/eval_obj" --json "$R/${TAG}__eval_obj.json" > /dev/null
  for S in dataset_eval_paper dataset_eval dataset_eval_far; do
    $Y eval --weights "$DET" --data "$M/$S" --json "$R/${TAG}__$S.json" > /dev/null
  done
  $Y eval --weights "$DET" --data "$ABL" --json "$R/${TAG}__randomized.json" > /dev/null
done
python3 - "$R" <<'PY'
import json, sys, pathlib
r = pathlib.Path(sys.argv[1]); rows = []
splits = ["framed", "eval_obj", "dataset_eval_paper", "dataset_eval", "dataset_eval_far", "randomized"]
for tag in ["main", "obj"]:
    cells = []
    for s in splits:
        m = json.loads((r / f"{tag}__{s}.json").read_text())
        cells.append(f"{100 * m['fpr_negatives']:.0f}%" if s == "framed" else
                     f"{m['mean_iou']:.3f} / {m['recall_50']:.3f} / {m['ap_50']:.3f} / {100 * m['fpr_negatives']:.1f}%")
    rows.append(f"| {tag} ({m['threshold']:.3f}) | " + " | ".join(cells) + " |")
head = ("| detector (threshold) | framed negatives (100): with a box | object split seed 1 (200 + 200) | paper seed 1, 3-9 m |"
        " mixed seed 1, 3-9 m | mixed 3-16 m | randomized |\n|---|---|---|---|---|---|---|")
(r / "table.md").write_text("mean IoU / recall@0.5 / AP@0.5 / negatives with a box\n\n" + head + "\n" + "\n".join(rows) + "\n")
print((r / "table.md").read_text())
PY
