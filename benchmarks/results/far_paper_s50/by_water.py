"""Session 50: the servo's 50 `hard` episodes (servo_hard_*.json here) by the water each one drew and its start
distance (the episode's `shortest`), replaying each seed's reset without rendering. Run from the repository root
after commands.sh; writes by_water.json."""

import json
from collections import defaultdict
from pathlib import Path

from gatevision.nav.env import GateNavEnv, NavEnvConfig

R = Path(__file__).parent
TAGS = ("main", "farpaper", "shipped", "turbid")


def main() -> None:
    env = GateNavEnv(NavEnvConfig(image_size=None, start="hard"))
    runs = {t: {e["seed"]: e for e in json.loads((R / f"servo_hard_{t}.json").read_text())["episodes"]} for t in TAGS}
    water = {}
    for seed in runs["main"]:
        env.reset(seed=seed)
        water[seed] = env.water.water_type
    env.close()
    cells = defaultdict(lambda: {t: [0, 0] for t in TAGS})  # (water, far) -> tag -> [successes, episodes]
    for seed, e in runs["main"].items():
        key = f"{water[seed]}, {'>= 12 m' if e['shortest'] >= 12.0 else '< 12 m'}"
        for t in TAGS:
            cells[key][t][0] += runs[t][seed]["outcome"] == "success"
            cells[key][t][1] += 1
    out = {"episodes": {s: {"water": water[s], "start_distance_m": round(runs["main"][s]["shortest"], 2),
                            **{t: runs[t][s]["outcome"] for t in TAGS}} for s in sorted(water)},
           "cells": {k: {t: f"{a}/{n}" for t, (a, n) in v.items()} for k, v in sorted(cells.items())}}
    (R / "by_water.json").write_text(json.dumps(out, indent=2) + "\n")
    print("| water, start distance | " + " | ".join(TAGS) + " |\n|---|" + "---|" * len(TAGS))
    for k, v in out["cells"].items():
        print(f"| {k} | " + " | ".join(v[t] for t in TAGS) + " |")


if __name__ == "__main__":
    main()
