"""Does a blind turn's peak confidence point at the gate? The star search's cue, measured.

On each seeded episode of a start preset (default ``hard``: the gate 5-15 m away, out of
view), the vehicle is turned on the spot at its start position through ``--headings``
equal steps and the detector reads every view (the env's own renderer and water, as in an
episode). The peak confidence of the turn and its heading are what ``StarSearch`` keeps
(``StarConfig.cue_confidence``: a peak at or above it puts the first leg on the peak's
heading). Printed and written: per cue threshold, the share of episodes whose peak reaches it
and, of those, how many point within ``--tolerance`` degrees of the gate's true bearing
(a leg along it keeps the gate in the camera's 62-degree view as it closes in), by distance.

    python scripts/turn_cue.py --detector weights/detector.onnx --episodes 50 --seed 200000 \\
        --out benchmarks/results/turn_cue_s22/hard_200000.json
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from gatevision.nav.env import GateNavEnv, NavEnvConfig
from gatevision.tinyyolo.runtime import GateDetector

CUES = (0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.2, 0.5)
SEEN = 0.5
"""``StarConfig.threshold``: a box this confident hands back to the controller (no search)."""


def wrap(deg: np.ndarray) -> np.ndarray:
    return (np.asarray(deg) + 180.0) % 360.0 - 180.0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--detector", default="weights/detector.onnx", help="detector .onnx (its input size sets the camera)")
    p.add_argument("--start", default="hard", help="start preset")
    p.add_argument("--condition", default=None,
                   help="a robustness-suite condition's env (e.g. murky: its water types; its start, if it names one, "
                        "replaces --start); its detector faults are not applied (a clean detector)")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=200_000, help="first episode seed")
    p.add_argument("--headings", type=int, default=24, help="views per turn (equal steps)")
    p.add_argument("--tolerance", type=float, default=25.0, help="degrees from the gate's bearing that count as on it")
    p.add_argument("--out", default=None, help="JSON file for the per-episode readings and the table")
    args = p.parse_args(argv)
    if args.episodes < 1 or args.headings < 4:
        raise SystemExit("turn_cue: --episodes must be >= 1 and --headings >= 4")
    if not Path(args.detector).is_file():
        raise SystemExit(f"turn_cue: detector {args.detector!r} does not exist (an .onnx file)")
    det = GateDetector(args.detector)
    overrides = {"start": args.start}
    if args.condition:
        from gatevision.nav.robust import CONDITIONS

        if args.condition not in CONDITIONS:
            raise SystemExit(f"turn_cue: unknown condition {args.condition!r}; known: {', '.join(CONDITIONS)}")
        overrides.update(CONDITIONS[args.condition].env_overrides())
    env = GateNavEnv(NavEnvConfig(image_size=det.input_size, **overrides))
    steps = np.arange(args.headings) * 360.0 / args.headings
    rows = []
    for k in tqdm(range(args.episodes), desc="turns"):
        env.reset(seed=args.seed + k)
        start = env.state
        to_gate = env.gate_centre[:2] - start.position[:2]
        bearing = float(wrap(np.degrees(np.arctan2(to_gate[1], to_gate[0]) - start.yaw)))  # ccw from the start heading
        images = []
        for h in steps:
            env.state = replace(start, yaw=float(start.yaw + np.radians(h)))
            images.append(env._render_camera())
        conf = det(np.stack(images), outputs=("bbox",))["bbox"][:, 0]
        i = int(np.argmax(conf))
        rows.append({"seed": args.seed + k, "distance": float(np.linalg.norm(to_gate)), "bearing": bearing,
                     "peak": float(conf[i]), "peak_heading": float(steps[i]),
                     "error": float(abs(wrap(steps[i] - bearing))), "median": float(np.median(conf)),
                     "confidences": [round(float(c), 4) for c in conf]})
    start_used = env.config.start
    env.close()
    peak, err = np.array([r["peak"] for r in rows]), np.array([r["error"] for r in rows])
    dist = np.array([r["distance"] for r in rows])
    on = err <= args.tolerance
    seen = peak >= SEEN
    table = []
    for cue in CUES:  # what the star would follow: a peak in [cue, SEEN); a box at SEEN ends the search
        follow = (peak >= cue) & ~seen
        table.append({"cue": cue, "followed": int(follow.sum()), "on_gate": int(np.sum(follow & on)),
                      "off_gate": int(np.sum(follow & ~on)), "episodes": len(rows)})
    print(f"{len(rows)} episodes, start {start_used!r}, condition {args.condition}, seed {args.seed}: distance {dist.min():.1f}-{dist.max():.1f} m; "
          f"the peak points at the gate (<= {args.tolerance:g} deg) in {int(on.sum())}; median peak {np.median(peak):.3f}, "
          f"median of the turn's medians {np.median([r['median'] for r in rows]):.3f}")
    print(f"a box >= {SEEN:g} during the turn (the search does not start): {int(seen.sum())}, of them peaking on "
          f"the gate {int(np.sum(seen & on))}; the star's cue then decides on the others:")
    print(f"cue    followed (peak in [cue, {SEEN:g}))  on the gate  off it")
    for t in table[:-1]:
        print(f"{t['cue']:<6g} {t['followed']:>29d}  {t['on_gate']:>11d}  {t['off_gate']:>6d}")
    for lo, hi in ((5, 9), (9, 12), (12, 16)):
        m = (dist >= lo) & (dist < hi)
        if m.any():
            print(f"{lo}-{hi} m: {int(m.sum())} episodes, median peak {np.median(peak[m]):.3f}, "
                  f"peak on the gate {int(np.sum(on[m]))}")
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"args": vars(args), "start_used": start_used, "seen": int(seen.sum()),
                                   "seen_on_gate": int(np.sum(seen & on)), "table": table, "episodes": rows},
                                  indent=1) + "\n")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
