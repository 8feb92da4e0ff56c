"""The shipped `bbox` controller with both shipped detectors, paired on the suite's seeds: its cells with
`weights/detector.onnx` (plain_cells/, `--out runs/robust_s45_plain` in commands.sh) against those with
`weights/detector_mixed.onnx` (cells/), both run at session 45's commit. Same controller file and reflex settings:
only the detector's digest differs in the cells' keys (checked). Writes detector_pairs.json beside this file.

    python benchmarks/results/robust_s45/detector_pairs.py
"""

import json
from pathlib import Path

from gatevision.nav.robust import mcnemar_exact

HERE = Path(__file__).resolve().parent
OLD, NEW = HERE / "plain_cells", HERE / "cells"
CONTROLLER = "bbox+escape+star"


def outcomes(path: Path) -> tuple[dict, dict[int, bool]]:
    cell = json.loads(path.read_text())
    return cell["key"], {int(e["seed"]): e["outcome"] == "success" for e in cell["episodes"]}


def main() -> None:
    rows, wins, losses = [], 0, 0
    print("| condition | `detector.onnx` | `detector_mixed.onnx` | mixed vs plain |")
    print("|---|---|---|---|")
    for new_file in sorted(NEW.glob(f"*__{CONTROLLER}.json")):
        condition = new_file.name.split("__")[0]
        old_key, old = outcomes(OLD / new_file.name)
        new_key, new = outcomes(new_file)
        differ = sorted(k for k in set(old_key) | set(new_key) if old_key.get(k) != new_key.get(k))
        assert differ == ["detector"], (condition, differ)
        w = sum(new[s] and not old[s] for s in old)
        lo = sum(old[s] and not new[s] for s in old)
        wins, losses = wins + w, losses + lo
        rows.append({"condition": condition, "plain": sum(old.values()) / len(old), "mixed": sum(new.values()) / len(new),
                     "wins": w, "losses": lo, "p": mcnemar_exact(w, lo)})
        r = rows[-1]
        print(f"| {condition} | {r['plain']:.2f} | {r['mixed']:.2f} | +{w} -{lo} (p {r['p']:.2g}) |")
    p = mcnemar_exact(wins, losses)
    print(f"| all {len(rows)} conditions ({len(rows) * 30} episodes) | | | +{wins} -{losses} (p {p:.2g}) |")
    (HERE / "detector_pairs.json").write_text(json.dumps({"rows": rows, "wins": wins, "losses": losses, "p": p},
                                                         indent=2) + "\n")


if __name__ == "__main__":
    main()
