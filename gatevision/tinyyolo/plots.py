"""Figures of a detector run: curves (paper Fig. 9), IoU histogram (Fig. 10), examples (Fig. 11)."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
from matplotlib.figure import Figure
import numpy as np  # noqa: E402


def curves(train_csv: Path, history: list[dict], out: Path) -> None:
    steps, losses = [], []
    if Path(train_csv).exists():
        with open(train_csv) as fh:
            for row in csv.DictReader(fh):
                steps.append(int(row["step"]))
                losses.append(float(row["loss"]))
    fig = Figure(figsize=(11, 4))
    ax1, ax2 = fig.subplots(1, 2)
    if steps:
        ax1.plot(steps, losses, lw=0.8, alpha=0.6, label="train (batch)")
    if history:
        ax1.plot([h["step"] for h in history], [h["loss"] for h in history], "o-", label="test")
        ax2.plot([h["step"] for h in history], [h["mean_iou"] for h in history], "o-", label="mean IoU (test positives)")
        ax2.plot([h["step"] for h in history], [h["recall_50"] for h in history], "s--", label="recall @ IoU 0.5")
        ax2.plot([h["step"] for h in history], [h["fpr_negatives"] for h in history], "^:", label="FPR on negatives")
    ax1.set_yscale("log")
    ax1.set_xlabel("step")
    ax1.set_ylabel("loss (Eq. 12)")
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.set_xlabel("step")
    ax2.set_ylim(0, 1)
    ax2.legend()
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def iou_histogram(counts: list[int], edges: list[float], out: Path, title: str = "IoU on the test set") -> None:
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    ax.bar(edges[:-1], counts, width=np.diff(edges), align="edge", edgecolor="k")
    ax.set_xlabel("IoU of the predicted box with the ground truth (positives)")
    ax.set_ylabel("images")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def examples(images: list[np.ndarray], boxes: list[np.ndarray], pred: np.ndarray, out: Path, threshold: float,
             count: int = 16, tile: int = 208) -> None:
    """Test images, ground truth red, prediction green (solid above the threshold, thin below)."""
    tiles = []
    for i in range(min(count, len(images))):
        img = cv2.resize(images[i], (tile, tile), interpolation=cv2.INTER_AREA).copy()
        for cx, cy, w, h in boxes[i]:
            cv2.rectangle(img, (int((cx - w / 2) * tile), int((cy - h / 2) * tile)),
                          (int((cx + w / 2) * tile), int((cy + h / 2) * tile)), (255, 0, 0), 2)
        c, cx, cy, w, h = pred[i]
        thick = 2 if c >= threshold else 1
        cv2.rectangle(img, (int((cx - w / 2) * tile), int((cy - h / 2) * tile)),
                      (int((cx + w / 2) * tile), int((cy + h / 2) * tile)), (0, 255, 0), thick)
        cv2.putText(img, f"C={c:.2f}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(img)
    while len(tiles) % 4:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.concatenate(tiles[i:i + 4], axis=1) for i in range(0, len(tiles), 4)]
    cv2.imwrite(str(out), np.concatenate(rows, axis=0)[:, :, ::-1])
