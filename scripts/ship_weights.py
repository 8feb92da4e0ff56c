"""Copy the models of a finished main-job run into ``weights/`` with their recorded
metrics, onboard pilots, a model card and checksums.

    python scripts/ship_weights.py runs/main

Writes weights/detector.onnx, detector.pt, teacher_oracle-bb.zip, controller_<features>.zip,
pilot_<features>.onnx, metrics.json, MODEL_CARD.md, SHA256SUMS. The commit and the
pipeline config of the run are recorded in metrics.json.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str]) -> int:
    from gatevision import weights
    from gatevision.nav.sb3 import export_pilot

    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    run = Path(argv[0])
    out = weights.root()
    out.mkdir(exist_ok=True)
    cfg = json.loads((run / "pipeline_config.json").read_text())
    shutil.copy(run / "detector" / "detector.onnx", out / "detector.onnx")
    shutil.copy(run / "detector" / "best.pt", out / "detector.pt")  # weights, config, threshold (no optimizer)
    shutil.copy(run / "teacher" / "best.zip", out / "teacher_oracle-bb.zip")
    metrics = {"commit": _commit(), "run": str(run), "pipeline_config": cfg,
               "detector": json.loads((run / "detector" / "eval_other_seed.json").read_text()),
               "detector_training": json.loads((run / "detector" / "summary.json").read_text()),
               "controllers": {}}
    for features in cfg["students"]:
        shutil.copy(run / f"student_{features}" / "student.zip", out / f"controller_{features}.zip")
        export_pilot(out / f"controller_{features}.zip", out / f"pilot_{features}.onnx")
    for f in sorted((run / "eval").glob("*.json")):
        metrics["controllers"][f.stem] = json.loads(f.read_text())["summary"]
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    files = sorted(p.name for p in out.iterdir() if p.suffix in (".onnx", ".pt", ".zip", ".json"))
    (out / "SHA256SUMS").write_text("".join(f"{weights.sha256(out / n)}  {n}\n" for n in files))
    print("\n".join(f"{n}: {(out / n).stat().st_size / 2 ** 20:.1f} MB" for n in files))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
