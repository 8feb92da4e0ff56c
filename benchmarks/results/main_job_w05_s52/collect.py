"""Session 52: copy the records of the width-0.5 main job's run folder (commands.sh's runs/main) beside this
script, and print its rows next to session 48's width-0.25 run (benchmarks/results/main_job_s48).

    python3 benchmarks/results/main_job_w05_s52/collect.py [/tmp/fresh_s52/runs/main]
"""

import json
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BASE = HERE.parent / "main_job_s48"
DETECTOR_FILES = ("detector/eval_other_seed.json", "detector/eval_other_seed_far.json",
                  "detector/eval_other_seed_paper_look.json", "detector/eval_other_seed_far_paper_look.json",
                  "detector/summary.json", "detector_base/summary.json", "detector_far/summary.json",
                  "teacher/summary.json")


def collect(run: Path, here: Path = HERE) -> None:
    rows = {f.name: {k: json.loads(f.read_text()).get(k) for k in ("summary", "key")}
            for f in sorted((run / "eval").glob("*.json"))}
    (here / "eval_rows.json").write_text(json.dumps(rows, indent=1) + "\n")
    det = {name: json.loads((run / name).read_text()) for name in DETECTOR_FILES if (run / name).is_file()}
    (here / "detector_teacher.json").write_text(json.dumps(det, indent=1) + "\n")
    for name in ("pipeline_config.json", "report.md"):  # the report comes last: a run still going has none
        if (run / name).is_file():
            shutil.copy(run / name, here / name)
    for student in json.loads((run / "pipeline_config.json").read_text())["students"]:
        for part in ("rounds", "summary"):
            src = run / f"student_{student}" / f"{part}.json"
            if src.is_file():
                shutil.copy(src, here / f"student_{student}_{part}.json")


def table(base: Path = BASE, here: Path = HERE, labels=("width 0.25 (session 48)", "width 0.5 (session 52)")) -> str:
    old, new = (json.loads((d / "eval_rows.json").read_text()) for d in (base, here))
    if not new:
        old = {}
    lines = [f"| row | {labels[0]} | {labels[1]} |", "|---|---|---|"]
    for name in sorted(set(old) | set(new)):
        cell = [f"{r[name]['summary']['success_rate']:.2f} ({r[name]['summary']['timeouts']} timeouts)"
                if name in r else "-" for r in (old, new)]
        lines.append(f"| {name[:-5]} | {cell[0]} | {cell[1]} |")
    dold, dnew = (json.loads((d / "detector_teacher.json").read_text()) for d in (base, here))
    lines += ["", f"| detector split | {labels[0]} mean IoU / recall / AP@0.5 / FP | {labels[1]} |", "|---|---|---|"]
    for name in sorted(k for k in set(dold) | set(dnew) if "eval_other_seed" in k):
        cell = [f"{r[name]['mean_iou']:.3f} / {r[name]['recall_50']:.3f} / {r[name]['ap_50']:.3f} / "
                f"{100 * r[name]['fpr_negatives']:.1f}% (thr {r[name]['threshold']:.3f})" if name in r else "-"
                for r in (dold, dnew)]
        lines.append(f"| {name} | {cell[0]} | {cell[1]} |")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) > 1 or not (HERE / "eval_rows.json").is_file():
        collect(Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/fresh_s52/runs/main"))
    text = table()
    (HERE / "table.md").write_text(text + "\n")
    print(text)
