"""Re-choosing a trained detector's operating threshold on other data: a team's own labelled
pool photos (positives and negatives), or a synthetic split with more hard negatives.

The threshold a training run saves maximizes F1 on its own synthetic test split
(``metrics.choose_threshold``); on real photographs the false positives come out several times
higher (issue 9: 1.5% on the seed-1 split, 16% on the held-out TRANSDEC negatives), so a
deployed detector is best calibrated on photos of the pool it will see. ``recalibrate`` writes a
copy of the detector (``.onnx`` or ``.pt``, the same kind) whose saved threshold is chosen on the
given split, optionally under a cap on the false-positive share (``max_fpr``); the weights are
untouched, and the file records where its threshold came from (``threshold_source``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gatevision.tinyyolo.checkpoint import CheckpointError, load_checkpoint
from gatevision.tinyyolo.data import YoloDataset
from gatevision.tinyyolo.evaluate import predict_split
from gatevision.tinyyolo.metrics import best_ious, check_max_fpr, detection_metrics, pick_threshold, threshold_curve
from gatevision.tinyyolo.runtime import GateDetector


def check_out(weights: str | Path, out: str | Path) -> None:
    """Refuse an ``out`` that is not a new file of the detector's own kind (before any work)."""
    weights, out = Path(weights), Path(out)
    if out.suffix.lower() != weights.suffix.lower():
        raise ValueError(f"--out {str(out)!r} must have the detector's own suffix {weights.suffix!r}")
    itself = out.resolve() == weights.resolve()
    if out.exists() or itself:
        raise ValueError(f"--out {str(out)!r} exists{' (it is the detector itself)' if itself else ''}"
                         f": name a new file (nothing is overwritten)")


def write_threshold(weights: str | Path, out: str | Path, threshold: float, source: dict) -> Path:
    """A copy of detector ``weights`` at ``out`` (a new file, same suffix) whose saved operating
    threshold is ``threshold``, with ``source`` (JSON-able) stored beside it as
    ``threshold_source``. The copy is written to a temporary file and linked into place, so an
    ``out`` that appeared meanwhile is never replaced."""
    import os
    import tempfile

    weights, out = Path(weights), Path(out)
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold must be a box confidence in [0, 1], got {threshold!r}")
    check_out(weights, out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".tmp-{out.name}-", dir=out.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        if weights.suffix.lower() == ".onnx":
            import onnx

            try:
                proto = onnx.load(str(weights))
            except Exception as exc:
                raise CheckpointError(f"{str(weights)!r} is not a readable ONNX model: {exc}") from exc
            keep = [(p.key, p.value) for p in proto.metadata_props if p.key not in ("threshold", "threshold_source")]
            del proto.metadata_props[:]
            for key, value in [*keep, ("threshold", str(float(threshold))), ("threshold_source", json.dumps(source))]:
                entry = proto.metadata_props.add()
                entry.key, entry.value = key, value
            onnx.save(proto, str(tmp))
        else:
            import torch

            payload = load_checkpoint(weights)
            payload.update(threshold=float(threshold), threshold_source=source)  # ``metrics``: at the previous one
            torch.save(payload, tmp)
        try:
            os.link(tmp, out)  # fails if ``out`` exists: never a silent replace
        except FileExistsError as exc:
            raise ValueError(f"--out {str(out)!r} appeared while the threshold was chosen; nothing was overwritten") from exc
    finally:
        tmp.unlink(missing_ok=True)
    return out


def recalibrate(weights: str | Path, data: str | Path, out: str | Path | None, split: str = "test",
                max_fpr: float | None = None, missing_labels: str = "error", batch: int = 32,
                kinds: tuple[str, ...] | None = None, data_name: str | None = None) -> dict:
    """Choose ``weights``' threshold on ``data``'s ``split`` (F1 at IoU 0.5, at most ``max_fpr`` of
    the negatives with a box) and, with ``out``, write the re-thresholded copy. ``kinds``: only the
    images of these manifest kinds of a gatevision-datagen dataset (``YoloDataset.of_kinds``; None:
    all). ``data_name``: how the written file's ``threshold_source`` names ``data`` (None: its path as
    given). Returns the old and new thresholds, the metrics at each, and the whole threshold curve
    (for ``plot_curve``)."""
    if not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch size must be an integer >= 1, got {batch!r}")
    check_max_fpr(max_fpr)  # the arguments before any inference
    if out is not None:
        check_out(weights, out)
    det = GateDetector(weights)
    ds = YoloDataset.load(data, split, missing_labels=missing_labels)
    if kinds is not None:
        ds = ds.of_kinds(kinds)
    if len(ds) == 0:
        raise ValueError(f"{str(data)!r} split {split!r} holds no images to choose a threshold on")
    pred = predict_split(det, ds, batch)
    positive = np.array([len(b) > 0 for b in ds.boxes])
    ious = best_ious(pred, ds.boxes)
    curve = threshold_curve(pred[:, 0], ious, positive)
    new = pick_threshold(curve, max_fpr)
    source = {"data": str(data) if data_name is None else data_name, "split": split, "images": len(ds), "positives": int(positive.sum()),
              "negatives": int((~positive).sum()), "rule": "max F1 at IoU 0.5", "max_fpr": max_fpr,
              **({"kinds": list(kinds)} if kinds is not None else {}),
              "previous_threshold": det.threshold}
    result = {"weights": str(weights), "old_threshold": det.threshold, "threshold": new, "source": source,
              "at_old": detection_metrics(pred, ds.boxes, threshold=det.threshold),
              "at_new": detection_metrics(pred, ds.boxes, threshold=new),
              "curve": {k: v.tolist() for k, v in curve.items()}}
    if out is not None:
        result["out"] = str(write_threshold(weights, out, new, source))
    return result


def plot_curve(result: dict, path: str | Path) -> Path:
    """Recall, precision and the false-positive share against the threshold, both thresholds marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = {k: np.asarray(v) for k, v in result["curve"].items()}
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(c["threshold"], c["recall"], label="recall@0.5")
    ax.plot(c["threshold"], c["precision"], label="precision@0.5")
    ax.plot(c["threshold"], c["fpr"], label="negatives with a box")
    ax.axvline(result["old_threshold"], color="grey", ls=":", label=f"saved {result['old_threshold']:.3f}")
    ax.axvline(result["threshold"], color="black", ls="--", label=f"chosen {result['threshold']:.3f}")
    cap = result["source"]["max_fpr"]
    if cap is not None:
        ax.axhline(cap, color="tab:green", lw=0.8, ls="--")
    s = result["source"]
    ax.set(xlabel="confidence threshold", ylim=(0, 1.02), xlim=(0, 1),
           title=f"{Path(s['data']).name}/{s['split']}: {s['positives']} gates, {s['negatives']} negatives")
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
