"""The paper's experiments at a chosen size, over several seeds: Exp. 1 (reward forms) and
Exp. 2 (feature configurations). One table (mean and spread over seeds) and plots."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

CPU_FEATURES = ("oracle-bb", "bbox", "basic-bb", "conv")
"""Default subset of Exp. 2 on a CPU (the 13 names of Table 6 are all accepted)."""
METRICS = ("q_S", "q_E", "q_M", "q_C", "success_rate", "spl", "mean_reward", "mean_eval_reward", "mean_length")


def aggregate(rows: list[dict]) -> dict:
    """Mean and standard deviation over seeds of every metric."""
    out = {"seeds": len(rows)}
    for m in METRICS:
        vals = np.array([r[m] for r in rows], dtype=float)
        out[m] = float(vals.mean())
        out[f"{m}_std"] = float(vals.std())
    return out


def table(results: dict[str, dict]) -> str:
    lines = ["| configuration | seeds | success (all episodes) | q_S | q_E | q_M | q_C | SPL | mean reward | "
             "eval reward (Eq. 33) | train steps/s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        lines.append(f"| {name} | {r['seeds']} | {r['success_rate']:.2f} ± {r['success_rate_std']:.2f} | "
                     f"{r['q_S']:.2f} ± {r['q_S_std']:.2f} | {r['q_E']:.2f} ± {r['q_E_std']:.2f}"
                     f" | {r['q_M']:.2f} ± {r['q_M_std']:.2f} | {r['q_C']:.2f} ± {r['q_C_std']:.2f} | "
                     f"{r['spl']:.2f} ± {r['spl_std']:.2f} | {r['mean_reward']:.1f} ± {r['mean_reward_std']:.1f} | "
                     f"{r['mean_eval_reward']:.3f} ± {r['mean_eval_reward_std']:.3f} | {r.get('train_steps_per_s', 0):.0f} |")
    return "\n".join(lines)


def _plot(results: dict[str, dict], histories: dict[str, list], out: Path, title: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    fig, ax = plt.subplots(figsize=(max(5, 1.3 * len(names) + 2), 4))
    x = np.arange(len(names))
    for k, (metric, colour) in enumerate((("success_rate", "tab:green"), ("q_E", "tab:purple"), ("q_M", "tab:red"),
                                          ("q_C", "tab:gray"))):
        ax.bar(x + (k - 1.5) * 0.2, [results[n][metric] for n in names], 0.2,
               yerr=[results[n][f"{metric}_std"] for n in names], color=colour, label=metric, capsize=3)
    ax.set_xticks(x, names, rotation=20, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    bars = out / "outcomes.png"
    fig.savefig(bars, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, runs in histories.items():
        for i, h in enumerate(runs):
            if h:
                ax.plot([e["steps"] for e in h], [e["success_rate"] for e in h], "o-", ms=3, alpha=0.8,
                        label=name if i == 0 else None)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("success rate during training (eval episodes)")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    curves = out / "learning_curves.png"
    fig.savefig(curves, dpi=110)
    plt.close(fig)
    return [bars, curves]


def run_experiment(args) -> dict:
    from gatevision.features.registry import get_feature
    from gatevision.nav.evaluate import evaluate_policy, model_policy
    from gatevision.nav.sb3 import load_controller
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig, train_controller

    out = Path(args.out or f"runs/exp-{args.which}")
    out.mkdir(parents=True, exist_ok=True)
    ppo = replace(PPO_PRESETS[args.preset], total_steps=args.steps, max_minutes=args.max_minutes,
                  eval_every=max(args.steps // 3, 1))
    if args.which == "rewards":
        configs = {form: dict(features="oracle-bb" if args.detector is None else "bbox", reward_form=form)
                   for form in args.rewards}
    else:
        names = args.features or list(CPU_FEATURES)
        for n in names:
            get_feature(n)
        configs = {n: dict(features=n) for n in names}
    (out / "experiment.json").write_text(json.dumps({"which": args.which, "configs": configs, "seeds": args.seeds,
                                                     "ppo": ppo.__dict__, "episodes": args.episodes}, indent=2) + "\n")
    method = getattr(args, "method", "ppo")
    if method == "distill":
        return _run_distill_experiment(args, out, configs)
    results, histories = {}, {}
    for name, kw in configs.items():
        rows, hist, speeds = [], [], []
        for seed in range(args.seeds):
            cfg = NavTrainConfig(detector=args.detector, ppo=ppo, seed=seed,
                                 image_size=args.image_size or 416, **kw)
            run_dir = out / name / f"seed{seed}"
            done = run_dir / "final_eval.json"
            if done.exists():  # resumable: finished runs are kept
                row = json.loads(done.read_text())
            else:
                summary = train_controller(cfg, run_dir, overwrite=True, progress=not args.no_progress)
                model, _ = load_controller(run_dir / "best.zip")
                row = evaluate_policy(model_policy(model), cfg, episodes=args.episodes, seed=50_000)["summary"]
                row["train_steps_per_s"] = summary["steps_per_s"]
                done.write_text(json.dumps(row, indent=2) + "\n")
            rows.append(row)
            speeds.append(row["train_steps_per_s"])
            hist_path = run_dir / "eval_history.json"
            hist.append(json.loads(hist_path.read_text()) if hist_path.exists() else [])
        results[name] = {**aggregate(rows), "train_steps_per_s": float(np.mean(speeds))}
        histories[name] = hist
    text = table(results)
    figures = _plot(results, histories, out, f"Exp. {'1: reward forms' if args.which == 'rewards' else '2: features'}")
    report = out / "report.md"
    report.write_text(f"# Experiment: {args.which}\n\n{args.seeds} seeds x {args.steps} steps ({args.preset} preset), "
                      f"{args.episodes} evaluation episodes per run (mean ± std over seeds).\n\n{text}\n\n"
                      + "\n".join(f"![{f.stem}]({f.name})" for f in figures) + "\n")
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    return {"table": text, "report": str(report), "results": results}


def _run_distill_experiment(args, out: Path, configs: dict) -> dict:
    """Exp. 2 by distillation: every configuration x seed is a DAgger student of one shared
    teacher, evaluated with the real detector in the loop on the same seeded episodes."""
    from gatevision.nav.distill import DistillConfig, distill
    from gatevision.nav.evaluate import evaluate_policy, model_policy
    from gatevision.nav.sb3 import load_controller

    if args.which != "features":
        raise ValueError("--method distill applies to 'features' (Exp. 2); the reward forms need RL")
    if args.detector is None:
        raise ValueError("--method distill needs --detector (the students read the real detector)")
    (out / "experiment.json").write_text(json.dumps({"which": "features", "method": "distill",
                                                     "configs": list(configs), "seeds": args.seeds,
                                                     "teacher": args.teacher, "rounds": args.rounds,
                                                     "episodes_per_round": args.episodes_per_round,
                                                     "episodes": args.episodes}, indent=2) + "\n")
    results, histories = {}, {}
    for name in configs:
        rows = []
        for seed in range(args.seeds):
            run_dir = out / name / f"seed{seed}"
            done = run_dir / "final_eval.json"
            if done.exists():  # resumable: finished runs are kept
                rows.append(json.loads(done.read_text()))
                continue
            dcfg = DistillConfig(features=name, teacher=args.teacher, detector=args.detector, rounds=args.rounds,
                                 episodes_per_round=args.episodes_per_round, seed=seed,
                                 minutes=args.max_minutes, image_size=args.image_size,
                                 episode_steps=getattr(args, "episode_steps", 4000))
            summary = distill(dcfg, run_dir, resume=(run_dir / "distill_config.json").exists(),
                              progress=not args.no_progress)
            model, scfg = load_controller(run_dir / "student.zip")
            row = evaluate_policy(model_policy(model), scfg, episodes=args.episodes, seed=50_000)["summary"]
            row["train_steps_per_s"] = summary["frames"] / max(summary["minutes"] * 60, 1e-9)
            done.write_text(json.dumps(row, indent=2) + "\n")
            rows.append(row)
        results[name] = {**aggregate(rows), "train_steps_per_s": float(np.mean([r["train_steps_per_s"] for r in rows]))}
        histories[name] = []
    text = table(results).replace("train steps/s", "recorded decisions/s")
    figures = _plot(results, histories, out, "Exp. 2: features (DAgger students, real detector)")
    report = out / "report.md"
    report.write_text(f"# Experiment: features by distillation\n\nTeacher `{args.teacher}`, {args.seeds} seeds x "
                      f"{args.rounds} DAgger rounds x {args.episodes_per_round} episodes; {args.episodes} evaluation "
                      f"episodes per run with the real detector (mean ± std over seeds).\n\n{text}\n\n"
                      + "\n".join(f"![{f.stem}]({f.name})" for f in figures) + "\n")
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    return {"table": text, "report": str(report), "results": results}
