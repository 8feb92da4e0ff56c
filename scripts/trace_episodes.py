"""Trace single episodes of a robustness-suite cell: where each one ended in gate coordinates
(lateral, vertical, along the normal; m) and how confident the detector got near the gate.
Used for docs/RESULTS.md's reading of the ``servo-star`` misses in ``murky`` (session 16) and of the
paper-camera student's 5C misses (session 19, ``--camera paper``).

    python scripts/trace_episodes.py --controller servo-star --condition murky \
        --seeds 300003 300005 300012 300015 300021 --detector runs/far13/detector/detector.onnx

The suite's episodes are traced as the suite ran them: the whole cell (``--episodes`` seeds from
``--seed``, ``--envs`` envs side by side, the suite's defaults) is run again and the seeds asked for are
picked out of it. An episode alone in one env is not always the suite's: the policy's float sums
differ at 1e-7 between a batch of two and of one, and the closed loop can grow that into another
outcome (session 46: seed 300013 of the ``murky`` cell, the shipped ``bbox`` without reflexes and the
mixed detector, parts from its batch-of-two path at the 4th decision), and a cell's detector faults
are drawn from one stream for the whole batch.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def trace(controller: str, condition: str, seeds: list[int], detector: str | None, near: float = 3.5,
          camera: str | None = None, episodes: int = 30, first: int | None = None, envs: int = 2,
          image_size: int | None = None, servo_threshold: str | None = None) -> list[dict]:
    """Per seed: water type, outcome, end point in gate coordinates, and the highest box
    confidence (and decisions >= 0.5) while within ``near`` m of the gate plane; every seed from
    the cell of ``episodes`` seeds from ``first`` (the suite's ``SUITE_SEED``) run in ``envs`` envs,
    as ``run_suite`` runs it (``image_size``: the env's, as the suite's ``--image-size``)."""
    from gatevision.nav.evalrun import suite_controllers
    from gatevision.nav.evaluate import evaluate_policy
    from gatevision.nav.robust import CONDITIONS, SUITE_SEED

    sys.path.insert(0, str(Path(__file__).parent))
    from suite_by_water import water_of_seeds

    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; known: {', '.join(CONDITIONS)}")
    first = SUITE_SEED if first is None else first
    cell = list(range(first, first + episodes))
    outside = [s for s in seeds if s not in cell]
    if outside:
        raise ValueError(f"seeds {outside} are not in the cell's {first}..{first + episodes - 1} "
                         f"(--seed / --episodes as the suite's)")
    cond = CONDITIONS[condition]
    water = water_of_seeds(condition, seeds)
    make, cfg = list(suite_controllers([controller], detector, image_size, servo_threshold=servo_threshold,
                                       camera=camera).values())[0][:2]
    if cond.start:
        cfg = cfg.with_env(start=cond.start)
    n = min(envs, len(cell))
    inner, queue, slot_seed = make(n), list(cell), [None] * n
    confs: dict[int, list[float]] = {}

    def act(obs, starts):  # seeds go to the slots as run_episodes hands them out: in order, lowest slot first
        for i in np.flatnonzero(starts):
            slot_seed[i] = queue.pop(0)
            confs[slot_seed[i]] = []
        for i, s in enumerate(slot_seed):  # a slot that finished idles on and appends to its last seed's
            confs[s].append(float(obs["bbox"][i, 0]))  # list: only the episode's own decisions are read below
        return inner(obs, starts)

    result = evaluate_policy(act, cfg, seeds=cell, n_envs=n, env_overrides=cond.env_overrides(),
                             detector_faults=cond.detector_faults)
    by_seed = {int(e["seed"]): e for e in result["episodes"]}
    rows = []
    for s in seeds:
        e = by_seed[s]
        path = np.array(e["path"])  # gate coordinates: the state before each decision, then the last
        c = np.array(confs[s][:int(e["length"])])  # one per decision; a finished slot idles on after it
        close = np.abs(path[:len(c), 2]) < near
        rows.append({"seed": s, "water": water[s][0], "outcome": e["outcome"], "decisions": int(e["length"]),
                     "end": path[-1].round(2).tolist(),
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
    p.add_argument("--episodes", type=int, default=30, help="the cell's episodes, as the suite's --episodes")
    p.add_argument("--seed", type=int, default=None, help="the cell's first seed (default: the suite's, 300000)")
    p.add_argument("--envs", type=int, default=2, help="envs side by side, as the suite's (2)")
    p.add_argument("--image-size", type=int, default=None, help="the env's image size, as the suite's --image-size")
    p.add_argument("--servo-threshold", default=None, help="as the suite's --servo-threshold (servo@T columns)")
    args = p.parse_args(argv)
    print(f"| seed | water | outcome | decisions | end (lateral, vertical, normal) m | max conf < {args.near} m | "
          f"decisions >= 0.5 |")
    print("|---|---|---|---|---|---|---|")
    for r in trace(args.controller, args.condition, args.seeds, args.detector, args.near, args.camera,
                   args.episodes, args.seed, args.envs, args.image_size, args.servo_threshold):
        conf = "-" if r["max_conf_near"] is None else f"{r['max_conf_near']:.2f}"
        print(f"| {r['seed']} | {r['water']} | {r['outcome']} | {r['decisions']} | {r['end']} | {conf} | "
              f"{r['confident_near']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
