"""Session 51: the table of commands.sh (run from the repository root after it)."""

import json
from pathlib import Path

R = Path(__file__).parent
SPLITS = [("dataset_eval_paper", "paper seed 1, 3-9 m"), ("eval_far_paper", "paper seed 1, 3-16 m"),
          ("dataset_eval", "mixed seed 1, 3-9 m"), ("dataset_eval_far", "mixed seed 1, 3-16 m"),
          ("randomized", "randomized (200)"), ("obj1600", "mixed seed 1 with framed negatives (1600)"),
          ("framed400", "framed negatives (400) with a box")]
NAMES = {"main": "session 48's main job, width 0.25 (004694ba)", "w05": "the same recipe at width 0.5 (train.sh)",
         "w05s1": "the same at width 0.5, training seed 1 (SEED=1 train.sh)",
         "shipped": "shipped `detector.onnx` (paper look only, width 0.25)"}


def _pm(values: list[float], unit: str) -> str:
    """mean +- sample standard deviation of two or more values."""
    n = len(values)
    mean = sum(values) / n
    sd = (sum((v - mean) ** 2 for v in values) / (n - 1)) ** 0.5
    digits = 1 if unit == "%" else 3
    return f"{mean:.{digits}f} +- {sd:.{digits}f}{unit}"


def main() -> None:
    head = ("| detector (threshold) | " + " | ".join(s for _, s in SPLITS)
            + " | servo, 50 `hard`: success (SPL, timeouts: the failed seeds) |")
    rows = [head, "|" + "---|" * (len(SPLITS) + 2)]
    for tag, name in NAMES.items():
        if not (R / f"servo_hard_{tag}.json").exists():
            continue
        cells = []
        for split, _ in SPLITS:
            m = json.loads((R / f"{tag}__{split}.json").read_text())
            cells.append(f"{100 * m['fpr_negatives']:.1f}%" if split.startswith("framed") else
                         f"{m['mean_iou']:.3f} / {m['recall_50']:.3f} / {m['ap_50']:.3f} / {100 * m['fpr_negatives']:.1f}%")
        d = json.loads((R / f"servo_hard_{tag}.json").read_text())
        s, fails = d["summary"], [e["seed"] for e in d["episodes"] if e["outcome"] != "success"]
        thr = json.loads((R / f"{tag}__dataset_eval.json").read_text())["threshold"]
        rows.append(f"| {name} ({thr:.3f}) | " + " | ".join(cells) + f" | {s['success_rate']:.2f} ({s['spl']:.2f}, "
                    f"{s.get('timeouts', '?')}: {', '.join(map(str, fails)) or 'none'}) |")
    if (R / "servo_hard_w05s1.json").exists():  # the spread of the two width-0.5 seeds
        cells = []
        for split, _ in SPLITS:
            ms = [json.loads((R / f"{t}__{split}.json").read_text()) for t in ("w05", "w05s1")]
            keys = ("fpr_negatives",) if split.startswith("framed") else ("mean_iou", "recall_50", "ap_50", "fpr_negatives")
            cells.append(" / ".join(_pm([m[k] * (100 if k == "fpr_negatives" else 1) for m in ms],
                                        "%" if k == "fpr_negatives" else "") for k in keys))
        rates = [json.loads((R / f"servo_hard_{t}.json").read_text())["summary"]["success_rate"] for t in ("w05", "w05s1")]
        rows.append("| width 0.5, seeds 0 and 1: mean +- sd | " + " | ".join(cells) + f" | {_pm(rates, '')} |")
    text = ("mean IoU / recall@0.5 / AP@0.5 / negatives with a box, each detector at its own saved threshold\n\n"
            + "\n".join(rows) + "\n")
    (R / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
