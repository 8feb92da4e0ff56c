"""Detector trainings side by side: each run's test-split metrics (its ``eval.csv``) against step.

    python scripts/plot_eval_curves.py --out docs/sim2real_s37/budget.png \\
        "width 0.25=benchmarks/results/sim2real_ablation_s37_long/eval_all.csv" \\
        "width 0.5=benchmarks/results/sim2real_ablation_s37_w05/eval_all.csv"

Each argument is ``LABEL=PATH`` (or a bare PATH, labelled by its folder): an ``eval.csv`` of
``gatevision-train-yolo train`` or a run folder holding one. Draws mean IoU, AP@0.5 and the false
positive rate on the negatives, one panel each, every run on the same axes (the runs should share
a test split for the curves to be comparable: e.g. one data seed with several trainings).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

METRICS = (("mean_iou", "mean IoU (test positives)"), ("ap_50", "AP@0.5"), ("fpr_negatives", "FPR on negatives"))
COLUMNS = ("step", *(k for k, _ in METRICS))
"""The eval.csv columns read."""


def read_eval(spec: str) -> tuple[str, dict[str, list[float]]]:
    """``'LABEL=PATH'`` or ``'PATH'`` -> (label, {column: values}) from the ``eval.csv`` there (a
    spec that is itself an existing path is a path, whatever ``=`` it holds)."""
    label, path = ("", spec) if Path(spec).exists() or "=" not in spec else spec.split("=", 1)
    p = Path(path)
    if p.is_dir():
        p = p / "eval.csv"
    if not p.is_file():
        raise SystemExit(f"{spec!r}: no eval.csv at {str(p)!r} (give a training's eval.csv or its run folder)")
    with open(p, newline="") as f:
        rows = list(csv.DictReader(f))
    missing = set(COLUMNS) - set(rows[0] if rows else ())
    if not rows or missing:
        raise SystemExit(f"{str(p)!r}: not a detector eval.csv (no rows, or no column {', '.join(sorted(missing))})")
    cols: dict[str, list[float]] = {}
    for n, row in enumerate(rows, start=2):
        for k in COLUMNS:
            try:
                cols.setdefault(k, []).append(float(row[k]))
            except (TypeError, ValueError):
                raise SystemExit(f"{str(p)!r} line {n}: {k} is {row[k]!r}, not a number (a row still being "
                                 f"written?)") from None
    return label or p.resolve().parent.name, cols


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", metavar="LABEL=PATH")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--title", default=None)
    args = p.parse_args(argv)
    runs = [read_eval(s) for s in args.runs]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(METRICS), figsize=(4.2 * len(METRICS), 3.4))
    for ax, (key, name) in zip(axes, METRICS):
        for label, cols in runs:
            ax.plot(cols["step"], cols[key], marker="o", ms=3, label=label)
        ax.set_xlabel("step")
        ax.set_title(name, fontsize=10)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    if args.title:
        fig.suptitle(args.title, fontsize=10)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
