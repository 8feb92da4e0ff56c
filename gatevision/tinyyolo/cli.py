"""``gatevision-train-yolo`` (train | eval | export | threshold) and ``gatevision-export-onnx``."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from gatevision import cliconf
from gatevision.tinyyolo.checkpoint import CheckpointError
from gatevision.tinyyolo.metrics import format_metrics
from gatevision.tinyyolo.data import DatasetError
from gatevision.tinyyolo.runtime import TTA_MODES
from gatevision.tinyyolo.train import PRESETS, RunFolderError

ERRORS = (ValueError, FileNotFoundError, DatasetError, CheckpointError, RunFolderError, cliconf.ConfigFileError)
RUN_KEYS = ("data", "eval_data", "ddp_processes")
"""Keys of a run's ``train_config.json`` beside the config's own fields."""


def load_config(path: str, argv=()) -> tuple:
    """(TrainConfig, run keys) of a saved ``train_config.json`` (or a bare config file); its
    relative folders and init_from are found as ``cliconf.resolve_relative`` finds them (those
    not replaced by a flag in ``argv``)."""
    from gatevision.tinyyolo.train import TrainConfig

    data = cliconf.resolve_relative_keys(cliconf.read_config_file(path), path,
                                         {"data": "dir", "eval_data": "dir", "init_from": "file"}, argv)
    run = {k: data.pop(k) for k in RUN_KEYS if k in data}
    return TrainConfig.from_dict(data), run


def train_parser(base=None, run: dict | None = None) -> argparse.ArgumentParser:
    """The training flags. Without ``--config`` the preset's values are the base; with it, the
    file's (``base``; ``run`` holds its data folders), and a ``--preset`` given with it
    replaces them."""
    from gatevision.tinyyolo.train import TrainConfig

    run = run or {}
    p = argparse.ArgumentParser(
        prog="gatevision-train-yolo",
        description="Train the single-class TinyYOLO gate detector on a YOLO-layout dataset with the paper's loss "
                    "(Eq. 12-16). Subcommands: 'eval' (metrics of a checkpoint or ONNX file on any split), 'export' "
                    "(ONNX with the bbox/grid/basic/raw taps), 'threshold' (a copy of a detector with its operating "
                    "threshold chosen on other data, e.g. your own pool photos). Preset values are overridden by the "
                    "flags given.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--config", default=None, metavar="FILE", help=cliconf.CONFIG_HELP + " (a run's train_config.json)")
    p.add_argument("--data", required="data" not in run, default=run.get("data"),
                   help="dataset folder (YOLO layout: images/, labels/, data.yaml)")
    p.add_argument("--eval-data", default=run.get("eval_data"), help="dataset whose test split is evaluated (default: --data)")
    p.add_argument("--out", default="weights/tinyyolo", help="run folder: best.pt, last.pt, logs, plots")
    p.add_argument("--preset", choices=sorted(PRESETS), default=None if base is not None else "paper",
                   help="paper: Table 1 (GPU-sized); cpu: the CPU preset (45 min on 2 cores); tiny: smoke tests")
    p.add_argument("--steps", type=int, help="optimizer steps")
    p.add_argument("--batch-size", type=int, help="mini-batch size")
    p.add_argument("--lr", type=float, help="Adam learning rate")
    p.add_argument("--checkpoint-every", type=int, help="steps between checkpoint/eval/buffer redraw")
    p.add_argument("--buffer-size", type=int, help="images held in memory, redrawn at each checkpoint")
    p.add_argument("--width", type=float, help="channel multiplier of the network")
    p.add_argument("--input-size", type=int, help="network input size (multiple of 32)")
    p.add_argument("--activation", choices=("relu", "leaky"), help="activation function")
    p.add_argument("--augment", action=argparse.BooleanOptionalAction, default=None,
                   help="online augmentation on (the presets) or off (--no-augment)")
    p.add_argument("--augment-strength", choices=("paper", "strong"), default=None,
                   help="paper (the default): Table 1's set; strong: also water haze, sun flare, ISO noise, motion blur, "
                        "colour jitter, CLAHE (albumentations; the haze is gatevision's)")
    p.add_argument("--max-minutes", type=float, help="stop after this many minutes (final checkpoint kept)")
    p.add_argument("--device", help="auto, cpu or cuda")
    p.add_argument("--threads", type=int, help="torch CPU threads")
    p.add_argument("--seed", type=int, help="training seed")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from last.pt")
    p.add_argument("--overwrite", action="store_true", help="start again in a folder holding a run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    cliconf.add_config_flags(p, TrainConfig, base or PRESETS["paper"], title="TrainConfig fields",
                             skip=("model.width", "model.input_size", "model.activation", "augment"))
    return p


def config_from_args(args, base=None):
    """The preset (or ``base``, a ``--config`` file's config, unless a ``--preset`` is given)
    with the flags given."""
    cfg = PRESETS[args.preset] if args.preset is not None or base is None else base
    model_kw = {k: v for k, v in (("width", args.width), ("input_size", args.input_size),
                                  ("activation", args.activation)) if v is not None}
    if model_kw:
        cfg = replace(cfg, model=replace(cfg.model, **model_kw))
    kw = {k: getattr(args, k) for k in ("steps", "batch_size", "lr", "checkpoint_every", "buffer_size",
                                         "max_minutes", "device", "threads", "seed") if getattr(args, k) is not None}
    if args.augment is not None:
        kw["augment"] = args.augment
    if args.augment_strength is not None:
        kw["augment_strength"] = args.augment_strength
    return cliconf.apply_config_flags(replace(cfg, **kw), args)


def parse_train(argv: list[str]):
    """(TrainConfig, parsed flags) of a ``gatevision-train-yolo`` training command line."""
    path = cliconf.config_path(argv)
    base, run = load_config(path, argv) if path else (None, {})
    args = train_parser(base, run).parse_args(argv)
    return config_from_args(args, base), args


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
    p.add_argument("--kinds", nargs="+", default=None, metavar="KIND",
                   help="a gatevision-datagen dataset: only its images of these manifest kinds, e.g. "
                        "'negative_object' (the negatives framed on the pool's other objects); default: every image")
    p.add_argument("--tta", choices=TTA_MODES, default="none",
                   help="test-time augmentation: 'flip' also runs each image mirrored and averages the two boxes "
                        "(twice the inference; GateDetector(tta='flip'))")
    return p


def run_eval(argv) -> int:
    from gatevision.tinyyolo.evaluate import evaluate_detector
    from gatevision.tinyyolo.runtime import GateDetector

    args = eval_parser().parse_args(argv)
    detector = GateDetector(args.weights, tta=args.tta)
    metrics = evaluate_detector(detector, args.data, args.split, threshold=args.threshold, batch=args.batch_size,
                                missing_labels="negative" if args.unlabelled_negative else "error", kinds=args.kinds)
    metrics.update(weights=str(args.weights), data=str(args.data), split=args.split, backend=detector.backend,
                   tta=args.tta, **({"kinds": args.kinds} if args.kinds else {}))
    print(format_metrics(metrics))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(metrics, fh, indent=2)
    return 0


def threshold_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gatevision-train-yolo threshold",
        description="Choose a trained detector's operating confidence threshold on a labelled split (your own pool "
                    "photos with gates and without, or a synthetic split with hard negatives): the one of highest F1 "
                    "at IoU 0.5, optionally among those that put a box on at most --max-fpr of the negatives. Writes "
                    "a copy of the detector (same kind, weights untouched) with that threshold saved and its source "
                    "recorded; prints the metrics at the old and the new threshold.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--weights", required=True, help=".pt checkpoint or .onnx file")
    p.add_argument("--data", required=True, help="dataset folder (YOLO layout) holding the photos to calibrate on")
    p.add_argument("--split", default="test", help="split of --data (train, test, ...)")
    p.add_argument("--max-fpr", type=float, default=None,
                   help="at most this share of the negatives may get a box (e.g. 0.05); default: F1 alone")
    p.add_argument("--out", default=None, help="the re-thresholded detector (same suffix); default: only report")
    p.add_argument("--json", default=None, help="also write the result (both thresholds' metrics, the curve) here")
    p.add_argument("--plot", default=None, help="also plot recall, precision and false positives against the threshold")
    p.add_argument("--unlabelled-negative", action="store_true",
                   help="an image without a label file is a negative; default: a missing label file is an error")
    p.add_argument("--kinds", nargs="+", default=None, metavar="KIND",
                   help="a gatevision-datagen dataset: only its images of these manifest kinds, e.g. 'positive "
                        "negative_object' (the gates and the negatives framed on the pool's other objects, like "
                        "photos of buoys and boards); default: every image")
    p.add_argument("--batch-size", type=int, default=32)
    return p


def run_threshold(argv) -> int:
    from pathlib import Path

    from gatevision.tinyyolo.calibrate import plot_curve, recalibrate

    args = threshold_parser().parse_args(argv)
    for flag, path in (("--json", args.json), ("--plot", args.plot)):
        if path and any(Path(path).resolve() == Path(p).resolve() for p in (args.weights, args.out) if p):
            raise ValueError(f"{flag} {path!r} is the detector or its copy: name another file")
    result = recalibrate(args.weights, args.data, args.out, split=args.split, max_fpr=args.max_fpr,
                         missing_labels="negative" if args.unlabelled_negative else "error", batch=args.batch_size,
                         kinds=args.kinds)
    for name, key in (("saved", "at_old"), ("chosen", "at_new")):
        print(f"--- at the {name} threshold ---")
        print(format_metrics(result[key]))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    if args.plot:
        plot_curve(result, args.plot)
    print(f"threshold {result['old_threshold']:.4f} -> {result['threshold']:.4f}"
          + (f", written to {result['out']}" if "out" in result else " (no --out: nothing written)"))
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
    if Path(out).resolve() == Path(args.weights).resolve():
        raise ValueError(f"--out {out!r} is the checkpoint itself; the export would overwrite it: name an .onnx path")
    print(json.dumps(export_checkpoint(args.weights, out), indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "eval":
            return run_eval(argv[1:])
        if argv and argv[0] == "export":
            return run_export(argv[1:], prog="gatevision-train-yolo export")
        if argv and argv[0] == "threshold":
            return run_threshold(argv[1:])
        from gatevision.tinyyolo.train import train

        cfg, args = parse_train(argv)
        summary = train(cfg, args.data, args.out, eval_data=args.eval_data, resume=args.resume,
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
