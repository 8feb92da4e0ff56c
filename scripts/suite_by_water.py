"""Outcomes of a robustness-suite cell by the water each episode drew (issue 11's murky row).

A suite cell (``<suite out>/cells/<condition>__<controller>.json``) records each episode's seed
and outcome, not its water. This replays each seed's reset in the condition's env (no rendering,
no detector: a reset draws the same water for the same seed) and tabulates the outcomes by
Jerlov type, with the mean attenuation beta (1/m) and the distance 3 / beta at which a target's
contrast falls to 5% (the start is 5.9 m from the gate on the ``unity`` start).

    python scripts/suite_by_water.py runs/robust14/cells/murky__servo.json runs/robust14/cells/murky__bbox.json
    python scripts/suite_by_water.py CELL.json ... --json by_water.json
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np


def water_of_seeds(condition: str, seeds: list[int]) -> dict[int, tuple[str, float]]:
    """(Jerlov type, mean beta) of each seed's episode in ``condition``."""
    from gatevision.nav.env import GateNavEnv, NavEnvConfig
    from gatevision.nav.robust import CONDITIONS

    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; known: {', '.join(CONDITIONS)}")
    cond = CONDITIONS[condition]
    cfg = replace(NavEnvConfig(image_size=None, oracle=True), **cond.env_overrides())
    env = GateNavEnv(cfg)
    try:
        out = {}
        for s in seeds:
            env.reset(seed=int(s))
            out[int(s)] = (env.water.water_type, float(np.mean(env.water.beta)))
        return out
    finally:
        env.close()


def load_cell(path: Path) -> tuple[str, str, dict[int, str]]:
    """(condition, controller, {seed: outcome}) of a suite cell file."""
    try:
        cell = json.loads(path.read_text())
        episodes = cell["episodes"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{str(path)!r} is not a robustness-suite cell file ({exc})") from None
    condition, _, controller = path.stem.partition("__")
    if not controller:
        raise ValueError(f"{str(path)!r}: a cell file is named <condition>__<controller>.json")
    return condition, controller, {int(e["seed"]): str(e["outcome"]) for e in episodes}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("cells", nargs="+", type=Path, help="suite cell files of one condition")
    p.add_argument("--json", type=Path, default=None, help="also write the table here")
    args = p.parse_args(argv)
    cells = [load_cell(c) for c in args.cells]
    conditions = {c for c, _, _ in cells}
    if len(conditions) != 1:
        raise SystemExit(f"the cells are of several conditions {sorted(conditions)}; pass one condition's cells")
    condition = conditions.pop()
    seeds = sorted(set().union(*(o.keys() for _, _, o in cells)))
    water = water_of_seeds(condition, seeds)
    table = defaultdict(lambda: {"episodes": 0, "beta": 0.0, "controllers": defaultdict(lambda: defaultdict(int))})
    for s in seeds:
        kind, beta = water[s]
        row = table[kind]
        row["episodes"] += 1
        row["beta"] = beta
        for _, name, outcomes in cells:
            if s in outcomes:
                row["controllers"][name][outcomes[s]] += 1
    names = [n for _, n, _ in cells]
    print(f"condition {condition}: {len(seeds)} seeds, outcomes by water (success / episodes; other outcomes)")
    print("| water | beta (1/m) | 3/beta (m) | episodes | " + " | ".join(names) + " |")
    print("|---" * (4 + len(names)) + "|")
    result = {"condition": condition, "rows": []}
    for kind, row in sorted(table.items(), key=lambda kv: kv[1]["beta"]):
        cols = []
        for n in names:
            o = row["controllers"][n]
            other = ", ".join(f"{k} {v}" for k, v in sorted(o.items()) if k != "success")
            cols.append(f"{o.get('success', 0)}/{sum(o.values())}" + (f" ({other})" if other else ""))
        print(f"| {kind} | {row['beta']:.3f} | {3 / row['beta']:.1f} | {row['episodes']} | " + " | ".join(cols) + " |")
        result["rows"].append({"water": kind, "beta": row["beta"], "episodes": row["episodes"],
                               "outcomes": {n: dict(row["controllers"][n]) for n in names}})
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
