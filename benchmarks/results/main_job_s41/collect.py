"""Copy the figures of a session-41 main-job run folder here: the report, its config, every
evaluation row's summary and per-episode outcomes, the students' rounds and summaries, the
outcome bars. ``python benchmarks/results/main_job_s41/collect.py runs/main_s41 [DEST]`` (DEST: this
folder by default; session 42 collected ``runs/main_s42`` into ``benchmarks/results/main_job_s42``)."""

import json
import shutil
import sys
from pathlib import Path

run = Path(sys.argv[1])
here = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(__file__).parent
here.mkdir(parents=True, exist_ok=True)
rows = {}
for f in sorted((run / "eval").glob("*.json")):
    r = json.loads(f.read_text())
    rows[f.name] = {"summary": r["summary"], "key": r["key"],
                    "outcomes": [(e["seed"], e["outcome"]) for e in r["episodes"]]}
(here / "eval_rows.json").write_text(json.dumps(rows, indent=1) + "\n")
for name in ("report.md", "pipeline_config.json"):
    shutil.copy(run / name, here / name)
for png in ("outcomes.png", "outcomes_hard.png", "outcomes_paper-text.png"):
    if (run / "eval" / png).exists():
        shutil.copy(run / "eval" / png, here / png)
for student in sorted(run.glob("student_*")):
    if not (student / "summary.json").exists():  # still training: nothing of it is copied, and it says so
        print(f"{student}: no summary.json yet (a student still training), left out; collect again when it is done")
        continue
    (here / student.name).mkdir(exist_ok=True)
    for name in ("rounds.json", "summary.json", "distill_config.json"):
        shutil.copy(student / name, here / student.name / name)
print(f"{len(rows)} rows -> {here}")
