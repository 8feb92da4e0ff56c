"""The star search's first-leg cue, closed loop: a learned controller with the escape reflex and
the star search on top, on one robustness-suite condition, for several ``StarConfig.cue_confidence``
values on the same seeded episodes (paired). A cue of 0.5 or more switches the cue off: a turn's
peak is kept only while no box reaches the search's 0.5 threshold, so it never reaches 0.5.

    python scripts/star_cue.py --model bbox --condition murky --cues 0.1 0.5 --episodes 50 --seed 200000 \\
        --out benchmarks/results/star_cue_s22/murky_bbox_200000.json
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from gatevision.nav.evaluate import evaluate_policy, model_policy, reflex_policy
from gatevision.nav.robust import CONDITIONS, wilson
from gatevision.nav.sb3 import load_controller
from gatevision.reflex import make_reflexes
from gatevision.weights import detector_for, resolve_model


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--model", default="bbox", help="controller .zip or a shipped name (bbox, basic-bb)")
    p.add_argument("--detector", default=None, help="detector .onnx (default: the shipped one)")
    p.add_argument("--condition", default="murky", help="robustness-suite condition")
    p.add_argument("--cues", type=float, nargs="+", default=[0.1, 0.5], help="cue_confidence values to compare")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=200_000, help="first episode seed (the suite's is 300000)")
    p.add_argument("--envs", type=int, default=2)
    p.add_argument("--out", default=None, help="JSON file for the summaries and per-episode outcomes")
    args = p.parse_args(argv)
    if args.condition not in CONDITIONS:
        raise SystemExit(f"star_cue: unknown condition {args.condition!r}; known: {', '.join(CONDITIONS)}")
    if len(set(args.cues)) != len(args.cues):
        raise SystemExit(f"star_cue: --cues has a value twice: {args.cues}")
    if args.episodes < 1:
        raise SystemExit(f"star_cue: --episodes must be >= 1, got {args.episodes}")
    cond = CONDITIONS[args.condition]
    path = resolve_model(args.model)
    if not path or not Path(path).is_file():
        raise SystemExit(f"star_cue: controller {args.model!r} does not exist (a .zip or a shipped name)")
    model, cfg = load_controller(path, device="cpu")
    cfg = replace(cfg, detector=detector_for(cfg.features, args.detector))
    if cond.start:
        cfg = cfg.with_env(start=cond.start)
    base = make_reflexes(True, True)
    runs = {}
    for cue in args.cues:
        reflexes = replace(base, star=replace(base.star, cue_confidence=cue))
        result = evaluate_policy(reflex_policy(model_policy(model), args.envs, reflexes), cfg, episodes=args.episodes,
                                 seed=args.seed, n_envs=args.envs, env_overrides=cond.env_overrides(),
                                 detector_faults=cond.detector_faults)
        s = result["summary"]
        wins = sum(e["outcome"] == "success" for e in result["episodes"])
        runs[str(cue)] = {"summary": {**s, "successes": wins, "ci95": wilson(wins, len(result["episodes"]))},
                          "outcomes": {int(e["seed"]): e["outcome"] for e in result["episodes"]}}
        lo, hi = runs[str(cue)]["summary"]["ci95"]
        print(f"cue {cue:g}: success {s['success_rate']:.2f} [{lo:.2f}, {hi:.2f}], SPL {s['spl']:.2f}, "
              f"timeouts {s['timeouts']}", flush=True)
    if len(args.cues) == 2:
        a, b = (runs[str(c)]["outcomes"] for c in args.cues)
        only_a = sum(a[k] == "success" and b[k] != "success" for k in a)
        only_b = sum(b[k] == "success" and a[k] != "success" for k in a)
        print(f"paired: only cue {args.cues[0]:g} passes {only_a}, only cue {args.cues[1]:g} passes {only_b}")
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"args": vars(args), "model": path, "detector": cfg.detector, "runs": runs},
                                  indent=1) + "\n")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
