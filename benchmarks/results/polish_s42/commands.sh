# Session 42, at 48f1d91 (the experiments) and 4787e3c / 019eece (the pipeline stage, the --tta flag), this machine's
# 2 CPU cores, one job at a time. M: session 41's staged main-job folder (runs/main_s41: session 40's fresh-clone
# dataset, detector and teacher; its detector/detector.onnx is md5-identical to weights/detector_mixed.onnx, 44530f7d).
set -e
M=${M:-runs/main_s41}
# the last fine-tune at the paper's learning rate, two training seeds (~4.5 min each on idle cores)
for S in 0 1; do
  gatevision-train-yolo --config $M/detector/train_config.json --data $M/dataset_combined --eval-data $M/dataset_combined \
    --init-from $M/detector/best.pt --lr 1e-4 --steps 500 --checkpoint-every 250 --seed $S --out runs/polish_s42_seed$S --no-progress
  gatevision-train-yolo export --weights runs/polish_s42_seed$S/best.pt --out runs/polish_s42_seed$S/detector.onnx
  for d in dataset_eval_paper dataset_eval dataset_eval_far; do
    gatevision-train-yolo eval --weights runs/polish_s42_seed$S/detector.onnx --data $M/$d --split test --json seed$S/on_$d.json
  done
done
# (seed 0 was run without --seed: the config's seed is 0; its folder was /tmp/s42/lowlr, seed 1's /tmp/s42/lowlr_s1)
# the sim-to-real ablation's held-out splits (test seed 1; the same images as sessions 38-39's reference rows)
python scripts/sim2real_ablation.py --out runs/ablation_s42 --preset cpu --n 4000 --variants \
  --reference $M/detector/detector.onnx runs/polish_s42_seed0/detector.onnx runs/polish_s42_seed1/detector.onnx --seed 0 --test-seed 1
# flip test-time augmentation, each detector on the four splits with and without it (tta/<detector>__<split>__<tta>.json)
for pair in far_finetune=$M/detector/detector.onnx polish_seed0=runs/polish_s42_seed0/detector.onnx polish_seed1=runs/polish_s42_seed1/detector.onnx; do
  for d in $M/dataset_eval_paper $M/dataset_eval $M/dataset_eval_far runs/ablation_s42/test_all_on; do
    for t in none flip; do
      gatevision-train-yolo eval --weights ${pair#*=} --data $d --split test --tta $t --json tta/${pair%%=*}__$(basename $d)__$t.json
    done
  done
done
# (run with the splits at /tmp/s42/abl/test_all_on, the ablation call's --out then; the JSONs name that path)
# at_0519/: the two last fine-tunes at the far fine-tune's threshold, 0.518537163734436 (--threshold)
# flip_tta.py: the first look (before the flag existed), also the box fusion over neighbouring cells (no gain)
# the main job with the last fine-tune, staged: M's dataset, base and far detectors (detector/ -> detector_far/) and teacher
# copied into runs/main_s42, then gatevision-pipeline at the defaults of 4787e3c: its detector/detector.onnx is
# md5-identical to runs/polish_s42_seed0/detector.onnx (2c40c247)
mkdir -p runs/main_s42 && for d in dataset dataset_combined dataset_eval dataset_eval_far dataset_eval_paper dataset_far; do cp -al $M/$d runs/main_s42/; done
cp -r $M/detector_base $M/teacher $M/pipeline_config.json runs/main_s42/ && cp -r $M/detector runs/main_s42/detector_far
gatevision-pipeline --out runs/main_s42 --students bbox
