"""Trace single episodes of a robustness-suite cell: where each one ended in gate coordinates
(lateral, vertical, along the normal; m) and how confident the detector got near the gate.
Used for docs/RESULTS.md's reading of the ``servo-star`` misses in ``murky`` (session 16) and of the
paper-camera student's 5C misses (session 19, ``--camera paper``).

    python scripts/trace_episodes.py --controller servo-star --condition murky \
        --seeds 300003 300005 300012 300015 300021 --detector runs/far13/detector/detector.onnx

A seed of the suite (``--suite robust``, seeds 300000-) replays the same episode here, because
each episode is a function of its seed (``evaluate_policy`` with one env).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def trace(controller: str, condition: str, seeds: list[int], detector: str | None, near: float = 3.5,
          camera: str | None = None) -> list[dict]:
    """Per seed: water type, outcome, end point in gate coordinates, and the highest box
    confidence (and decisions >= 0.5) while within ``near`` m of the gate plane."""
    from gatevision.nav.evalrun import suite_controllers
    from gatevision.nav.evaluate import evaluate_policy
    from gatevision.nav.robust import CONDITIONS

    sys.path.insert(0, str(Path(__file__).parent))
    from suite_by_water import water_of_seeds

    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; known: {', '.join(CONDITIONS)}")
    cond = CONDITIONS[condition]
    water = water_of_seeds(condition, seeds)
    make, cfg = list(suite_controllers([controller], detector, None, camera=camera).values())[0][:2]
    if cond.start:
        cfg = cfg.with_env(start=cond.start)
    rows = []
    for s in seeds:
        confs: list[float] = []
        inner = make(1)

        def act(obs, starts, inner=inner, confs=confs):
            confs.append(float(obs["bbox"][0, 0]))
            return inner(obs, starts)

        e = evaluate_policy(act, cfg, episodes=1, seed=s, n_envs=1, env_overrides=cond.env_overrides(),
                            detector_faults=cond.detector_faults)["episodes"][0]
        path = np.array(e["path"])  # gate coordinates: the state before each decision, then the last
        c = np.array(confs[:len(path)])
        close = np.abs(path[:len(c), 2]) < near
        rows.append({"seed": s, "water": water[s][0], "outcome": e["outcome"], "end": path[-1].round(2).tolist(),
                     "max_conf_near": float(c[close].max()) if close.any() else None,
                     "confident_near": int((c[close] >= 0.5).sum())})
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--controller", required=True, help="a suite controller name (servo, servo-star, bbox, X.zip ...)")
    p.add_argument("--condition", required=True, help="a robustness-suite condition, e.g. murky")
    p.add_argument("--seeds", type=int, nargs="+", required=True, help="episode seeds (the suite's: 300000-)")
    p.add_argument("--detector", default=None, help="detector .onnx (default: the shipped one)")
    p.add_argument("--near", type=float, default=3.5, help="distance to the gate plane counted as near, m")
    from gatevision.sim.camera import CAMERAS

    p.add_argument("--camera", choices=tuple(CAMERAS), default=None,
                   help="the servos' camera, as the suite's --camera (a learned controller keeps its own)")
    args = p.parse_args(argv)
    print(f"| seed | water | outcome | end (lateral, vertical, normal) m | max conf < {args.near} m | decisions >= 0.5 |")
    print("|---|---|---|---|---|---|")
    for r in trace(args.controller, args.condition, args.seeds, args.detector, args.near, args.camera):
        conf = "-" if r["max_conf_near"] is None else f"{r['max_conf_near']:.2f}"
        print(f"| {r['seed']} | {r['water']} | {r['outcome']} | {r['end']} | {conf} | {r['confident_near']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
