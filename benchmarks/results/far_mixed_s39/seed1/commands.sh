# Session 39, at fcbff5c, CPU alone: training seed 1 of the far fine-tune on the same data (runs/far_mixed39_seed1 made
# with far/, eval_far/ and combined/ linked to runs/far_mixed39/, so nothing is rendered again).
MAIN=/tmp/fresh_s38/runs/main OUT=runs/far_mixed39_seed1 SEED=1 bash scripts/far_mixed_detector.sh > /work/logs/seed1far.log 2>&1
cp runs/far_mixed39_seed1/detector/detector.onnx runs/far_mixed39_seed1/far_mixed39_seed1.onnx
.venv/bin/python scripts/sim2real_ablation.py --out runs/ablation_s39_ref --preset cpu --n 4000 --variants \
  --reference runs/far_mixed39_seed1/far_mixed39_seed1.onnx --seed 0 --test-seed 1 > /work/logs/seed1far_abl.log 2>&1
.venv/bin/gatevision-train-yolo eval --weights runs/far_mixed39_seed1/detector/detector.onnx --data runs/eval_far_paper_seed1 \
  --split test --json runs/far_mixed39_seed1/det_on_farpaper_seed1.json >> /work/logs/seed1far.log 2>&1
