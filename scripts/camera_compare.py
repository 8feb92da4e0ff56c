"""Two robustness-suite runs side by side (issue 11's camera decision): the same conditions and
seeds, one controller name per run and column, success rate with the 95% Wilson interval. Reads
the suites' cell files (``<suite out>/cells/<condition>__<controller>.json``); conditions present
in both runs only. Writes a Markdown table and a grouped bar plot.

    python scripts/camera_compare.py \
        --a benchmarks/results/robust_s18/cells --a-label square --b benchmarks/results/pcam_s19/suite/cells \
        --b-label paper --pair servo servo --pair bbox bbox_paper --pair bbox+escape+star bbox_paper+escape+star \
        --md benchmarks/results/pcam_s19/square_vs_paper.md --png docs/pcam_s19/square_vs_paper.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def load_cells(folder: Path) -> dict[tuple[str, str], dict]:
    """{(condition, controller): cell} of a suite's cells folder."""
    if not folder.is_dir():
        raise SystemExit(f"{folder}: not a folder of suite cells (<suite out>/cells)")
    cells = {}
    for path in sorted(folder.glob("*__*.json")):
        condition, controller = path.stem.split("__", 1)
        cells[(condition, controller)] = json.loads(path.read_text())
    return cells


def compare(a: dict, b: dict, pairs: list[tuple[str, str]]) -> list[dict]:
    """Rows (condition, pair index, successes / episodes / ci / spl of each run) for the conditions
    where every pair has a cell in both runs, in the order of run ``a``'s files."""
    conditions = []
    for condition, _ in a:
        if condition not in conditions and all((condition, x) in a and (condition, y) in b for x, y in pairs):
            conditions.append(condition)
    rows = []
    for condition in conditions:
        for k, (x, y) in enumerate(pairs):
            row = {"condition": condition, "pair": k}
            for side, cells, name in (("a", a, x), ("b", b, y)):
                s = cells[(condition, name)]["summary"]
                row[side] = {"controller": name, "successes": s["successes"], "episodes": s["episodes"],
                             "ci95": s["ci95"], "spl": s["spl"]}
            rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--a", required=True, type=Path, help="first suite's cells folder")
    p.add_argument("--b", required=True, type=Path, help="second suite's cells folder")
    p.add_argument("--a-label", default="a")
    p.add_argument("--b-label", default="b")
    p.add_argument("--pair", nargs=2, action="append", required=True, metavar=("A_NAME", "B_NAME"),
                   help="a controller of the first run and its counterpart in the second (repeat)")
    p.add_argument("--md", default=None, help="write the table here")
    p.add_argument("--png", default=None, help="write the plot here")
    args = p.parse_args(argv)
    a, b = load_cells(args.a), load_cells(args.b)
    rows = compare(a, b, [tuple(x) for x in args.pair])
    if not rows:
        raise SystemExit("no condition has a cell of every --pair in both runs")
    head = "| condition | " + " | ".join(f"{x} ({args.a_label}) | {y} ({args.b_label})" for x, y in args.pair) + " |"
    lines = [head, "|---" * (1 + 2 * len(args.pair)) + "|"]
    by_condition: dict[str, list[dict]] = {}
    for row in rows:
        by_condition.setdefault(row["condition"], []).append(row)
    fmt = lambda c: f"{c['successes']}/{c['episodes']} / {c['spl']:.2f}"  # noqa: E731
    for condition, group in by_condition.items():
        lines.append(f"| {condition} | " + " | ".join(f"{fmt(r['a'])} | {fmt(r['b'])}" for r in group) + " |")
    text = "\n".join(lines)
    print(text)
    if args.md:
        Path(args.md).parent.mkdir(parents=True, exist_ok=True)
        Path(args.md).write_text(f"Cells: successes / episodes / SPL; {args.a_label}: {args.a}, "
                                 f"{args.b_label}: {args.b}\n\n{text}\n")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np

        conditions = list(by_condition)
        n = len(args.pair)
        width = 0.8 / (2 * n)
        fig, ax = plt.subplots(figsize=(min(16, 2 + 1.6 * len(conditions)), 4.5))
        colours = plt.get_cmap("tab10")
        for k, (x, y) in enumerate(args.pair):
            for j, (side, label, hatch) in enumerate((("a", args.a_label, ""), ("b", args.b_label, "//"))):
                cells = [next(r[side] for r in by_condition[c] if r["pair"] == k) for c in conditions]
                rate = np.array([c["successes"] / c["episodes"] for c in cells])
                lo = rate - np.array([c["ci95"][0] for c in cells])
                hi = np.array([c["ci95"][1] for c in cells]) - rate
                pos = np.arange(len(conditions)) - 0.4 + width * (2 * k + j + 0.5)
                ax.bar(pos, rate, width, yerr=[lo, hi], capsize=2, color=colours(k), hatch=hatch,
                       edgecolor="white" if not hatch else "black", linewidth=0.5,
                       label=f"{x if side == 'a' else y} ({label})")
        ax.set_xticks(np.arange(len(conditions)), conditions, rotation=20)
        ax.set_ylim(0, 1.05)
        ax.axhline(0.9, color="grey", ls="--", lw=0.8)
        ax.set_ylabel("success rate (95% CI)")
        ax.legend(fontsize=8, ncol=n, loc="upper center", bbox_to_anchor=(0.5, 1.18))
        fig.tight_layout()
        Path(args.png).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.png, dpi=110)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
