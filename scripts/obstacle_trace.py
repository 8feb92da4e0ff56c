"""Trace the servo in the robustness suite's ``obstacle`` (or ``nominal``) condition with the
oracle box and no camera: per seed, the start, buoy-cluster and gate-centre depths, the outcome,
the decisions in contact, the escapes started and where the episode ended in gate coordinates
(lateral, vertical, along the normal; m). docs/RESULTS.md's session-17 reading of the obstacle cell
(the vehicle pinned on the cluster's anchor rope, and ``servo-escape`` freeing it) comes from

    python scripts/obstacle_trace.py --condition obstacle            # the servo: 14 of 30
    python scripts/obstacle_trace.py --condition obstacle --escape   # servo-escape: 30 of 30
    python scripts/obstacle_trace.py --condition nominal --escape    # no escape fires

Seeds 300000-300029 by default: the suite's (each episode is a function of its seed).
"""

from __future__ import annotations

import argparse


def trace(condition: str, escape: bool, seeds: list[int]) -> list[dict]:
    from gatevision.nav.env import GateNavEnv, NavEnvConfig
    from gatevision.nav.robust import CONDITIONS
    from gatevision.nav.servo import ServoConfig, VisualServo

    if condition not in ("obstacle", "nominal"):
        raise ValueError(f"condition must be obstacle or nominal, got {condition!r}")
    env = GateNavEnv(NavEnvConfig(image_size=None, oracle=True, disturb=CONDITIONS[condition].disturb))
    rows = []
    try:
        for seed in seeds:
            obs, info = env.reset(seed=seed)
            start_z, buoys = float(env.state.position[2]), env._prop_poses.get("buoys")
            servo = VisualServo(ServoConfig(escape=escape))
            contacts = escapes = 0
            while True:
                action = servo(obs["oracle"], float(obs["depth"][0]), float(obs["imu"][8]))
                escapes += servo.reflex.phase == "back" and servo.reflex.left == servo.config.reflex.escape_back - 1
                obs, _, term, trunc, info = env.step(action)
                contacts += bool(info["collision"])
                if term or trunc:
                    break
            rows.append({"seed": seed, "start_z": start_z, "gate_z": float(env.gate_centre[2]),
                         "buoys_z": None if buoys is None else float(buoys.position[2]), "outcome": info["outcome"],
                         "contacts": contacts, "escapes": int(escapes),
                         "end": [round(float(v), 2) for v in info["gate_coords"]]})
    finally:
        env.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--condition", default="obstacle", choices=("obstacle", "nominal"))
    p.add_argument("--escape", action="store_true", help="the servo with its escape reflex (servo-escape)")
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(300_000, 300_030)))
    args = p.parse_args(argv)
    rows = trace(args.condition, args.escape, args.seeds)
    print("| seed | start z | buoys z | gate z | outcome | decisions in contact | escapes | end (lat, vert, normal) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        bz = "-" if r["buoys_z"] is None else f"{r['buoys_z']:.2f}"
        print(f"| {r['seed']} | {r['start_z']:.2f} | {bz} | {r['gate_z']:.2f} | {r['outcome']} | {r['contacts']} | "
              f"{r['escapes']} | {r['end']} |")
    n = sum(r["outcome"] == "success" for r in rows)
    print(f"\n{'servo-escape' if args.escape else 'servo'}, {args.condition}, oracle box: {n} of {len(rows)} passed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
