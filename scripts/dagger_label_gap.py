"""Per DAgger round of a distillation run: can the student infer its teacher's labels?

For every recorded decision the detector is run again on the stored frame, and the table
says how often the teacher was searching (the servo's search action), whether the side it
turned to agrees with the side where the *detector* (the student's input) last saw the gate
in that episode, how long ago that was (in decisions; the student's truncated BPTT window is
``tbptt``), and how often the oracle box and the detector disagree about whether the gate is
in view. Meant for servo teachers (their search action is recognisable); a learned teacher's
search rows read as 0.

    python scripts/dagger_label_gap.py RUN_DIR DETECTOR.onnx [--rounds 3 5 6 7] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gatevision.nav.distill import DaggerData, decode
from gatevision.tinyyolo.runtime import GateDetector

SEEN = 0.5
"""The servo's confidence threshold (``ServoConfig.threshold``)."""


def round_gap(data: dict[str, np.ndarray], det: GateDetector, tbptt: int) -> dict:
    offs, n = data["offsets"], len(data["episode"])
    boxes = np.concatenate([det(decode([data["jpeg"][offs[j]:offs[j + 1]] for j in range(i, min(n, i + 64))]),
                                outputs=("bbox",))["bbox"] for i in range(0, n, 64)])
    teacher = data["teacher_action"]
    searching = np.isclose(teacher[:, 0], 0.0) & np.isclose(np.abs(teacher[:, 3]), 0.5)
    seen, oracle_seen = boxes[:, 0] >= SEEN, data["oracle"][:, 0] > 0.5
    agree, since_seen = [], []
    side, since, episode = 1.0, 0, -1
    for j in range(n):
        if data["episode"][j] != episode:  # the servo starts every episode turning clockwise
            side, since, episode = 1.0, 0, data["episode"][j]
        if seen[j]:
            side, since = (1.0 if boxes[j, 1] >= 0.5 else -1.0), 0
        else:
            since += 1
        if searching[j] and not seen[j]:
            agree.append(np.sign(teacher[j, 3]) == side)
            since_seen.append(since)
    since_seen = np.array(since_seen)
    return {"decisions": n, "teacher_searching": float(searching.mean()),
            "turn_agrees_with_detector_side": float(np.mean(agree)) if agree else float("nan"),
            "median_decisions_since_detector_saw_gate": float(np.median(since_seen)) if agree else float("nan"),
            "beyond_tbptt": float(np.mean(since_seen > tbptt)) if agree else float("nan"),
            "oracle_sees_detector_not": float((oracle_seen & ~seen).mean()),
            "neither_sees": float((~oracle_seen & ~seen).mean())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="distillation run folder (data/, rounds.json, distill_config.json)")
    p.add_argument("detector", help="the detector the student read (.onnx)")
    p.add_argument("--rounds", type=int, nargs="+", default=None, help="rounds to analyse (default: all)")
    p.add_argument("--json", default=None, help="also write the rows here")
    args = p.parse_args(argv)
    run = Path(args.run)
    for need in (run / "rounds.json", run / "distill_config.json", run / "data"):
        if not need.exists():
            p.error(f"{str(need)!r} does not exist: {str(run)!r} is not a distillation run folder")
    rounds = json.loads((run / "rounds.json").read_text())
    tbptt = json.loads((run / "distill_config.json").read_text()).get("tbptt", 32)
    det = GateDetector(args.detector, threads=1)
    data = DaggerData(run / "data")
    rows = []
    print("| round | decisions | success of the rollouts | final loss | teacher searching | its turn agrees with "
          "the detector's last side | median decisions since the detector saw the gate | share > tbptt | "
          "oracle sees, detector not |\n|---|---|---|---|---|---|---|---|---|")
    for r in args.rounds if args.rounds is not None else range(len(rounds)):
        if not 0 <= r < len(rounds):
            p.error(f"round {r} is not in {str(run)!r} (rounds 0..{len(rounds) - 1})")
        row = {"round": r, "success_rate": rounds[r]["success_rate"], "loss": rounds[r]["losses"][-1],
               **round_gap(data.load(r), det, tbptt)}
        rows.append(row)
        print(f"| {r} | {row['decisions']} | {row['success_rate']:.2f} | {row['loss']:.3f} | "
              f"{row['teacher_searching']:.2f} | {row['turn_agrees_with_detector_side']:.2f} | "
              f"{row['median_decisions_since_detector_saw_gate']:.0f} | {row['beyond_tbptt']:.2f} | "
              f"{row['oracle_sees_detector_not']:.2f} |", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
