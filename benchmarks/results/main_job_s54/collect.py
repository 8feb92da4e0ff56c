"""Session 54: copy the records of the uninterrupted main job's run folder (commands.sh's runs/main) beside this
script, and print its rows next to session 52's run of the same configuration, stitched from two stops and resumes
(benchmarks/results/main_job_w05_s52, whose collect.py does the work).

    python3 benchmarks/results/main_job_s54/collect.py [/tmp/fresh_s54/runs/main]
"""

import importlib.util
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BASE = HERE.parent / "main_job_w05_s52"
_spec = importlib.util.spec_from_file_location("collect_s52", BASE / "collect.py")
s52 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(s52)

if __name__ == "__main__":
    if len(sys.argv) > 1 or not (HERE / "eval_rows.json").is_file():
        s52.collect(Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/fresh_s54/runs/main"), here=HERE)
    text = s52.table(BASE, HERE, labels=("session 52 (stitched)", "session 54 (uninterrupted)"))
    (HERE / "table.md").write_text(text + "\n")
    print(text)
