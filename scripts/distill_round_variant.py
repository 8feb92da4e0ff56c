"""Closed-loop check of one round's training: copy a distillation run's rounds 0..R (rollouts),
its students 0..R-1 and their rows, train round R again from student R-1 with settings changed,
and score the new student R alone on round R+1's seeded episodes (``--score-last``). The base run's
own student R scored the same episodes if it ran past round R (its ``rounds.json``).

    python scripts/distill_round_variant.py runs/r3base 3 runs/r3var_episode --set loss_weighting=episode
    python scripts/distill_round_variant.py runs/r3base 3 runs/r3var_lr --set learning_rate=0.0003

Each ``--set KEY=VALUE`` edits one ``DistillConfig`` field (VALUE is read as JSON, else kept as a
string). ``rounds`` becomes R + 1 and ``score_last`` true; the resume refuses a change that moves
the beta of the rounds copied. Prints one ``RESULT`` line; OUT holds an ordinary run folder."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from gatevision import cliconf
from gatevision.nav.distill import DistillConfig, distill


def _value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("base", type=Path, help="a distillation run folder (distill_config.json, rounds.json, data/)")
    p.add_argument("round", type=int, help="R: the round to train again (>= 1)")
    p.add_argument("out", type=Path, help="new run folder (must not exist unless --overwrite)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a DistillConfig field to change")
    p.add_argument("--overwrite", action="store_true", help="replace OUT")
    args = p.parse_args()
    base, r = args.base, args.round
    history = json.loads((base / "rounds.json").read_text()) if (base / "rounds.json").is_file() else []
    if r < 1 or len(history) < r:
        raise SystemExit(f"round {r}: {str(base)!r} must hold rows of rounds 0..{r - 1} (it has {len(history)}); R >= 1")
    needed = [base / "data" / f"round_{k:03d}.npz" for k in range(r + 1)] + \
             [base / f"student_round_{k:03d}.zip" for k in range(r)]
    missing = [str(f) for f in needed if not f.is_file()]
    if missing:
        raise SystemExit(f"{str(base)!r} lacks {', '.join(missing)}")
    if args.out.exists():
        if not args.overwrite:
            raise SystemExit(f"{str(args.out)!r} exists; pass --overwrite to replace it")
        shutil.rmtree(args.out)
    saved = json.loads((base / "distill_config.json").read_text())
    for item in args.set:
        key, sep, text = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        if key in ("rounds", "score_last"):
            raise SystemExit(f"--set {key}: the script sets it (rounds = R + 1, score_last true)")
        saved[key] = _value(text)
    saved.update(rounds=r + 1, score_last=True)
    cfg = cliconf.config_from_dict(DistillConfig, saved)  # names an unknown field, checks the values
    (args.out / "data").mkdir(parents=True)
    for f in needed:
        shutil.copyfile(f, args.out / ("data" if f.suffix == ".npz" else "") / f.name)
    (args.out / "rounds.json").write_text(json.dumps(history[:r], indent=2) + "\n")
    (args.out / "distill_config.json").write_text(json.dumps(cfg.to_dict(), indent=2) + "\n")
    distill(cfg, args.out, resume=True, progress=False)
    row = json.loads((args.out / "rounds.json").read_text())[r]
    own = history[r].get("student_rollout") if len(history) > r else None
    print(f"RESULT round {r} with {' '.join(args.set) or 'no change'}: final loss {row['losses'][-1]:.4f}; "
          f"student {r} alone on round {r + 1}: {row.get('student_rollout')}; the base run's own: {own}", flush=True)


if __name__ == "__main__":
    main()
