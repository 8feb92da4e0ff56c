"""``gatevision-pipeline``: the main job. Every stage at a CPU-sized preset, one report.

1. dataset: Algorithm 1, the paper's 4000 + 400 images, plus a 400-image test split drawn
   with another seed (the detector is judged on scenes it never saw, threshold fixed before);
2. detector: TinyYOLO, ``cpu`` preset with a time limit, evaluated on the other-seed split,
   exported to ONNX (parity with torch checked);
3. controller: RecurrentPPO trained on ``oracle-bb`` with the measured model of the
   detector's errors (fast: no rendering), ``cpu`` preset with a time limit;
4. evaluation: the controller reading the real detector's box from rendered images, the
   visual-servo baseline on the same detector box, and both on the oracle box;
5. report.md with the figures and the tables.

Each stage is resumable: rerunning the command skips finished work.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from gatevision.datagen import DatagenConfig, generate, write_preview


@dataclass(frozen=True)
class PipelineConfig:
    """The CPU preset of the whole pipeline (about 50 minutes on a 2-core machine)."""

    train_n: int = 4000
    """Training images (the paper's 4000)."""
    test_n: int = 400
    """Test images (the paper's 400), and as many again with ``eval_seed``."""
    seed: int = 0
    """Seed of the training dataset and of the trainings."""
    eval_seed: int = 1
    """Seed of the independent detector test split."""
    workers: int = max(1, min(2, os.cpu_count() or 1))
    """Processes for data generation."""
    detector_minutes: float = 20.0
    """Time limit of the detector training (cpu preset)."""
    controller_minutes: float = 15.0
    """Time limit of the controller training (cpu preset)."""
    eval_episodes: int = 50
    """Seeded episodes per evaluated controller."""
    start: str = "paper"
    """Start preset of the evaluation episodes."""


def _stage(name: str) -> None:
    print(f"\n=== {name} ===", flush=True)


def run(cfg: PipelineConfig, out: Path, progress: bool = True) -> Path:
    from gatevision.features.adapter import BoxNoise
    from gatevision.nav.evaluate import evaluate_policy, format_table, model_policy, servo_policy
    from gatevision.nav import plots as nav_plots
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig, train_controller
    from gatevision.tinyyolo.export import export_checkpoint
    from gatevision.tinyyolo.metrics import format_metrics
    from gatevision.tinyyolo.train import PRESETS, train

    out.mkdir(parents=True, exist_ok=True)
    (out / "pipeline_config.json").write_text(json.dumps(asdict(cfg), indent=2) + "\n")
    times: dict[str, float] = {}

    _stage("1/4 dataset")
    t = time.perf_counter()
    data_dir, eval_dir = out / "dataset", out / "dataset_eval"
    summary = generate(DatagenConfig(n=cfg.train_n, test_n=cfg.test_n, seed=cfg.seed), data_dir, workers=cfg.workers,
                       progress=progress)
    generate(DatagenConfig(n=1, test_n=cfg.test_n, seed=cfg.eval_seed), eval_dir, workers=cfg.workers, progress=progress)
    write_preview(data_dir, out / "dataset_preview.png")
    times["dataset"] = time.perf_counter() - t

    _stage("2/4 detector")
    t = time.perf_counter()
    det_dir = out / "detector"
    if not (det_dir / "summary.json").exists():
        det_cfg = replace(PRESETS["cpu"], max_minutes=cfg.detector_minutes, seed=cfg.seed)
        train(det_cfg, data_dir, det_dir, resume=(det_dir / "last.pt").exists(), progress=progress)
    det_summary = json.loads((det_dir / "summary.json").read_text())
    onnx_path = det_dir / "detector.onnx"
    export = export_checkpoint(det_dir / "best.pt", onnx_path)
    det_eval = _detector_eval(onnx_path, eval_dir)
    (det_dir / "eval_other_seed.json").write_text(json.dumps(det_eval, indent=2) + "\n")
    times["detector"] = time.perf_counter() - t

    _stage("3/4 controller")
    t = time.perf_counter()
    ctrl_dir = out / "controller"
    ppo = replace(PPO_PRESETS["cpu"], max_minutes=cfg.controller_minutes)
    ctrl_cfg = NavTrainConfig(features="oracle-bb", box_noise=BoxNoise.measured(), ppo=ppo, seed=cfg.seed,
                              start=cfg.start)
    if not (ctrl_dir / "summary.json").exists():
        train_controller(ctrl_cfg, ctrl_dir, resume=(ctrl_dir / "last.zip").exists(), progress=progress)
    ctrl_summary = json.loads((ctrl_dir / "summary.json").read_text())
    times["controller"] = time.perf_counter() - t

    _stage("4/4 evaluation")
    t = time.perf_counter()
    from gatevision.nav.sb3 import load_controller

    model, _ = load_controller(ctrl_dir / "best.zip")
    with_detector = replace(ctrl_cfg, features="bbox", detector=str(onnx_path))
    runs = {
        "PPO-LSTM, detector box": (lambda: model_policy(model), with_detector),
        "servo, detector box": (lambda: servo_policy(2), with_detector),
        "PPO-LSTM, oracle box": (lambda: model_policy(model), ctrl_cfg),
        "servo, oracle box": (lambda: servo_policy(2), ctrl_cfg),
    }
    results, figures = {}, []
    for name, (make, run_cfg) in runs.items():
        cache = out / "eval" / f"{name.replace(' ', '_').replace(',', '')}.json"
        if cache.exists():
            result = json.loads(cache.read_text())
        else:
            print(f"evaluating {name} on {cfg.eval_episodes} episodes", flush=True)
            result = evaluate_policy(make(), run_cfg, episodes=cfg.eval_episodes, seed=100_000, n_envs=2)
            cache.parent.mkdir(parents=True, exist_ok=True)
            cache.write_text(json.dumps(result) + "\n")
        results[name] = {"name": name, **result["summary"]}
        if "detector" in name:
            fig = out / "eval" / f"paths_{cache.stem}.png"
            nav_plots.paths(result["episodes"], fig, title=f"{name} ({cfg.start} start)")
            figures.append(fig)
    nav_plots.outcome_bars(results, out / "eval" / "outcomes.png", title=f"{cfg.eval_episodes} episodes each")
    times["evaluation"] = time.perf_counter() - t

    for name in ("curves.png", "iou_hist.png", "examples.png"):
        if (det_dir / name).exists():
            shutil.copy(det_dir / name, out / f"detector_{name}")
    _controller_curve(ctrl_dir, out / "controller_curve.png")
    rel = lambda p: Path(p).relative_to(out).as_posix()  # noqa: E731
    best = det_summary["best_metrics"]
    lines = [
        "# gatevision pipeline report", "",
        "CPU preset, all stages on this machine; stage times: "
        + ", ".join(f"{k} {v / 60:.1f} min" for k, v in times.items()) + " (0 = reused from an earlier run).", "",
        "## 1. Synthetic dataset (Algorithm 1)", "",
        f"{summary['counts']['train']} training + {summary['counts']['test']} test images (seed {cfg.seed}) and "
        f"{cfg.test_n} test images with seed {cfg.eval_seed}, YOLO layout (`dataset/data.yaml`).", "",
        "![dataset preview](dataset_preview.png)", "",
        "## 2. TinyYOLO detector", "",
        f"`cpu` preset (width 0.25, 256 input, 8x8 grid): {det_summary['steps']} steps in "
        f"{det_summary['minutes']:.1f} min; best checkpoint at step {det_summary['best_step']} "
        f"(test mean IoU {best['mean_iou']:.3f}), operating threshold {best['threshold']:.2f} chosen on that split.", "",
        f"On the **independent seed-{cfg.eval_seed} test split** (threshold fixed beforehand), ONNX Runtime:", "",
        "```", format_metrics(det_eval), "```", "",
        "ONNX export parity with torch (max abs diff): "
        + ", ".join(f"{k} {v:.1e}" for k, v in export["max_abs_diff"].items()), "",
        "![curves](detector_curves.png)", "", "![IoU histogram](detector_iou_hist.png)", "",
        "![examples: ground truth red, prediction green](detector_examples.png)", "",
        "## 3. Controller (RecurrentPPO, LSTM)", "",
        f"Trained on `oracle-bb` with the measured detector-error model ({asdict(BoxNoise.measured())}), reward "
        f"`complex`, `{cfg.start}` start, `cpu` PPO preset: {ctrl_summary['steps']} steps in "
        f"{ctrl_summary['minutes']:.1f} min ({ctrl_summary['steps_per_s']:.0f} steps/s). Evaluated with the real "
        f"detector's box from rendered 416x416 images (ONNX Runtime).", "",
        "![learning curve](controller_curve.png)", "",
        "## 4. Evaluation", "",
        f"{cfg.eval_episodes} seeded episodes per row (same seeds for every row). success_rate = successes / all "
        f"episodes; q_S, q_E, q_M are the paper's, over |T| = |S| + |E| + |M| (Eq. 25-27, timeouts left out); q_C = "
        f"share of episodes with a collision; SPL = success weighted by path length.", "",
        format_table(list(results.values())), "",
        f"![outcomes]({rel(out / 'eval' / 'outcomes.png')})", "",
        *[f"![paths]({rel(f)})\n" for f in figures],
    ]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def _detector_eval(onnx_path: Path, data: Path) -> dict:
    import numpy as np

    from gatevision.tinyyolo.data import YoloDataset
    from gatevision.tinyyolo.metrics import detection_metrics
    from gatevision.tinyyolo.runtime import GateDetector

    det = GateDetector(onnx_path)
    ds = YoloDataset.load(data, "test")
    preds = [det([ds.read(i) for i in range(s, min(s + 32, len(ds)))], outputs=("bbox",))["bbox"]
             for s in range(0, len(ds), 32)]
    return detection_metrics(np.concatenate(preds), ds.boxes, threshold=det.threshold)


def _controller_curve(ctrl_dir: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hist = json.loads((ctrl_dir / "eval_history.json").read_text()) if (ctrl_dir / "eval_history.json").exists() else []
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if hist:
        steps = [h["steps"] for h in hist]
        for key, style in (("success_rate", "o-"), ("q_M", "s--"), ("q_E", "^:"), ("q_C", "x-.")):
            ax.plot(steps, [h[key] for h in hist], style, label=key)
    ax.set_xlabel("environment steps")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("controller evaluations during training (oracle box)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    d = PipelineConfig()
    p = argparse.ArgumentParser(prog="gatevision-pipeline", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="runs/main", help="run folder (resumable)")
    p.add_argument("--train-n", type=int, default=d.train_n, help="training images")
    p.add_argument("--test-n", type=int, default=d.test_n, help="test images (per test split)")
    p.add_argument("--seed", type=int, default=d.seed, help="dataset and training seed")
    p.add_argument("--workers", type=int, default=d.workers, help="data generation processes")
    p.add_argument("--detector-minutes", type=float, default=d.detector_minutes, help="detector training limit")
    p.add_argument("--controller-minutes", type=float, default=d.controller_minutes, help="controller training limit")
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes, help="episodes per evaluated controller")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    try:
        cfg = PipelineConfig(train_n=args.train_n, test_n=args.test_n, seed=args.seed, workers=args.workers,
                             detector_minutes=args.detector_minutes, controller_minutes=args.controller_minutes,
                             eval_episodes=args.eval_episodes)
        report = run(cfg, Path(args.out), progress=not args.no_progress)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"gatevision-pipeline: error: {exc}", file=sys.stderr)
        return 2
    print(f"\nreport: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
