"""``gatevision-train-yolo`` (train | eval | export) and ``gatevision-export-onnx``."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from gatevision.tinyyolo.checkpoint import CheckpointError
from gatevision.tinyyolo.metrics import format_metrics
from gatevision.tinyyolo.data import DatasetError
from gatevision.tinyyolo.train import PRESETS, RunFolderError

ERRORS = (ValueError, FileNotFoundError, DatasetError, CheckpointError, RunFolderError)


def train_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gatevision-train-yolo",
        description="Train the single-class TinyYOLO gate detector on a YOLO-layout dataset with the paper's loss "
                    "(Eq. 12-16). Subcommands: 'eval' (metrics of a checkpoint or ONNX file on any split), 'export' "
                    "(ONNX with the bbox/grid/basic/raw taps). Preset values are overridden by the flags given.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--data", required=True, help="dataset folder (YOLO layout: images/, labels/, data.yaml)")
    p.add_argument("--eval-data", default=None, help="dataset whose test split is evaluated (default: --data)")
    p.add_argument("--out", default="weights/tinyyolo", help="run folder: best.pt, last.pt, logs, plots")
    p.add_argument("--preset", choices=sorted(PRESETS), default="paper",
                   help="paper: Table 1 (GPU-sized); cpu: the CPU preset (45 min on 2 cores); tiny: smoke tests")
    p.add_argument("--steps", type=int, help="optimizer steps")
    p.add_argument("--batch-size", type=int, help="mini-batch size")
    p.add_argument("--lr", type=float, help="Adam learning rate")
    p.add_argument("--checkpoint-every", type=int, help="steps between checkpoint/eval/buffer redraw")
    p.add_argument("--buffer-size", type=int, help="images held in memory, redrawn at each checkpoint")
    p.add_argument("--width", type=float, help="channel multiplier of the network")
    p.add_argument("--input-size", type=int, help="network input size (multiple of 32)")
    p.add_argument("--activation", choices=("relu", "leaky"), help="activation function")
    p.add_argument("--no-augment", action="store_true", help="train without online augmentation")
    p.add_argument("--augment-strength", choices=("paper", "strong"), default="paper",
                   help="strong: also fog, sun flare, ISO noise, motion blur, colour jitter, CLAHE (albumentations)")
    p.add_argument("--max-minutes", type=float, help="stop after this many minutes (final checkpoint kept)")
    p.add_argument("--device", help="auto, cpu or cuda")
    p.add_argument("--threads", type=int, help="torch CPU threads")
    p.add_argument("--seed", type=int, help="training seed")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from last.pt")
    p.add_argument("--overwrite", action="store_true", help="start again in a folder holding a run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def config_from_args(args):
    cfg = PRESETS[args.preset]
    model_kw = {k: v for k, v in (("width", args.width), ("input_size", args.input_size),
                                  ("activation", args.activation)) if v is not None}
    if model_kw:
        cfg = replace(cfg, model=replace(cfg.model, **model_kw))
    kw = {k: getattr(args, k) for k in ("steps", "batch_size", "lr", "checkpoint_every", "buffer_size",
                                         "max_minutes", "device", "threads", "seed") if getattr(args, k) is not None}
    if args.no_augment:
        kw["augment"] = False
    if args.augment_strength != "paper":
        kw["augment_strength"] = args.augment_strength
    return replace(cfg, **kw)


def eval_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gatevision-train-yolo eval",
                                description="Evaluate a .pt checkpoint or .onnx detector on a dataset split.",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--weights", required=True, help=".pt checkpoint or .onnx file")
    p.add_argument("--data", required=True, help="dataset folder (YOLO layout)")
    p.add_argument("--split", default="test", help="split to evaluate (train, test, ...)")
    p.add_argument("--threshold", type=float, default=None,
                   help="confidence threshold (default: the one saved with the model)")
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--json", default=None, help="also write the metrics as JSON here")
    p.add_argument("--unlabelled-negative", action="store_true",
                   help="an image without a label file is a negative (e.g. real photos of other pool objects); "
                        "default: a missing label file is an error")
    return p


def run_eval(argv) -> int:
    import numpy as np

    from gatevision.tinyyolo.data import YoloDataset
    from gatevision.tinyyolo.metrics import detection_metrics
    from gatevision.tinyyolo.runtime import GateDetector

    args = eval_parser().parse_args(argv)
    detector = GateDetector(args.weights)
    dataset = YoloDataset.load(args.data, args.split,
                               missing_labels="negative" if args.unlabelled_negative else "error")
    preds = []
    for start in range(0, len(dataset), args.batch_size):
        images = [dataset.read(i) for i in range(start, min(start + args.batch_size, len(dataset)))]
        preds.append(detector(images, outputs=("bbox",))["bbox"])
    threshold = detector.threshold if args.threshold is None else args.threshold
    metrics = detection_metrics(np.concatenate(preds), dataset.boxes, threshold=threshold)
    metrics.update(weights=str(args.weights), data=str(args.data), split=args.split, backend=detector.backend)
    print(format_metrics(metrics))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(metrics, fh, indent=2)
    return 0


def export_parser(prog: str = "gatevision-export-onnx") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="Export a detector checkpoint to ONNX (outputs bbox, grid, "
                                "basic, raw; dynamic batch), check it with onnx.checker and report the max abs "
                                "difference to torch on random inputs.")
    p.add_argument("--weights", required=True, help=".pt checkpoint (e.g. weights/tinyyolo/best.pt)")
    p.add_argument("--out", default=None, help="ONNX path (default: the checkpoint's path with .onnx)")
    return p


def run_export(argv, prog: str = "gatevision-export-onnx") -> int:
    from pathlib import Path

    from gatevision.tinyyolo.export import export_checkpoint

    args = export_parser(prog).parse_args(argv)
    out = args.out or str(Path(args.weights).with_suffix(".onnx"))
    print(json.dumps(export_checkpoint(args.weights, out), indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "eval":
            return run_eval(argv[1:])
        if argv and argv[0] == "export":
            return run_export(argv[1:], prog="gatevision-train-yolo export")
        from gatevision.tinyyolo.train import train

        args = train_parser().parse_args(argv)
        summary = train(config_from_args(args), args.data, args.out, eval_data=args.eval_data, resume=args.resume,
                        overwrite=args.overwrite, progress=not args.no_progress)
        print(json.dumps(summary, indent=2, default=float))
        return 0
    except ERRORS as exc:
        print(f"gatevision-train-yolo: error: {exc}", file=sys.stderr)
        return 2


def export_main(argv: list[str] | None = None) -> int:
    try:
        return run_export(sys.argv[1:] if argv is None else argv)
    except ERRORS as exc:
        print(f"gatevision-export-onnx: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
