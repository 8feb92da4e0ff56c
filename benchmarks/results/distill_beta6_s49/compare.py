"""Session 49: the basic-bb (and bbox) students with --beta-rounds 6 against the default (4), episode by episode.

Each pair ran the same episodes (seed 100000 on, the detector 004694ba in the loop). Prints, per training seed and
start, both success rates and how many episodes failed for both, only for the default, only for --beta-rounds 6;
writes compare.json beside this file. Run from the repository root after commands.sh for seeds 0-2.
default_seed0_eval_*.json and default_bbox_seed0_eval_*.json are the s48 main job's own rows
(runs/main/eval/{basic-bb,bbox}_DAgger_student_detector*.json) with each episode's per-step path and velocity dropped."""

import json
from pathlib import Path

HERE = Path(__file__).parent
B = HERE.parent
STARTS = ("unity", "hard")
DEFAULT = {("basic-bb", 0): {s: HERE / f"default_seed0_eval_{s}.json" for s in STARTS},  # the s48 main job's rows
           ("basic-bb", 1): {s: B / f"main_students_episode_s47/bb_s1/eval_model_basic-bb_{s}-start.json" for s in STARTS},
           ("basic-bb", 2): {s: B / f"main_students_episode_s48_seed2/eval_{s}.json" for s in STARTS},
           ("bbox", 0): {s: HERE / f"default_bbox_seed0_eval_{s}.json" for s in STARTS},  # the s48 main job's rows
           ("bbox", 1): {s: B / f"main_students_episode_s47/bbox_s1/eval_model_bbox_{s}-start.json" for s in STARTS}}
MINE = {"basic-bb": "seed{}", "bbox": "bbox_seed{}"}
"""This session's folders (commands.sh with STUDENT=basic-bb / bbox)."""


def outcomes(path: Path) -> dict[int, bool]:
    return {e["seed"]: e["outcome"] == "success" for e in json.loads(path.read_text())["episodes"]}


def main() -> None:
    rows = []
    for (student, seed), files in DEFAULT.items():
        for start, path in files.items():
            mine = HERE / MINE[student].format(seed) / f"eval_{start}.json"
            if not mine.exists():
                print(f"{student} seed {seed} {start}: {mine} not there yet (run its script with SEED={seed})")
                continue
            a, b = outcomes(path), outcomes(mine)
            if a.keys() != b.keys():
                raise ValueError(f"{path} and {mine} hold different episodes")
            row = {"student": student, "seed": seed, "start": start, "episodes": len(a), "default": sum(a.values()) / len(a),
                   "beta_rounds_6": sum(b.values()) / len(b),
                   "fail_both": sum(not a[k] and not b[k] for k in a),
                   "fail_default_only": sum(not a[k] and b[k] for k in a),
                   "fail_beta6_only": sum(a[k] and not b[k] for k in a)}
            rows.append(row)
            print(f"{student:8s} seed {seed} {start:5s}: default {row['default']:.2f}, beta-rounds 6 {row['beta_rounds_6']:.2f}; failed "
                  f"both {row['fail_both']}, only default {row['fail_default_only']}, only beta-rounds 6 "
                  f"{row['fail_beta6_only']}")
    (HERE / "compare.json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
