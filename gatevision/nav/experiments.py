"""The paper's experiments at a chosen size, over several seeds: Exp. 1 (reward forms) and
Exp. 2 (feature configurations). One table (mean and spread over seeds) and plots."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from gatevision.cliconf import config_from_dict
from gatevision.features.registry import get_feature

CPU_FEATURES = ("oracle-bb", "bbox", "basic-bb", "conv")
"""Default subset of Exp. 2 on a CPU (the 13 names of Table 6 are all accepted)."""
METRICS = ("q_S", "q_E", "q_M", "q_C", "success_rate", "spl", "mean_reward", "mean_eval_return", "mean_eval_reward_per_step",
           "mean_length")


EXPERIMENTS = ("rewards", "features")
METHODS = ("ppo", "distill")


@dataclass(frozen=True)
class ExperimentConfig:
    """One grid: every (configuration, seed) run of Exp. 1 (``rewards``: the reward forms,
    Sec. 4.2) or Exp. 2 (``features``: the Table-6 configurations), trained by ``method``
    and evaluated on the same seeded episodes. CPU-sized defaults (the paper: 24 GPU-hours
    per run)."""

    which: str = "features"
    method: str = "ppo"
    """ppo: RecurrentPPO per run; distill: a DAgger student of ``teacher`` (features only)."""
    configs: tuple[str, ...] = CPU_FEATURES
    """Reward forms (``rewards``) or feature configurations (``features``)."""
    seeds: int = 2
    preset: str = "cpu"
    """PPO preset of every run (``nav.train.PPO_PRESETS``)."""
    steps: int = 150_000
    max_minutes: float | None = None
    """Wall-time limit per run (a resumed run gets it afresh)."""
    episodes: int = 30
    """Evaluation episodes per run (seeds ``eval_seed`` ...)."""
    eval_seed: int = 50_000
    detector: str | None = None
    image_size: int | None = None
    teacher: str = "servo"
    rounds: int = 6
    episodes_per_round: int = 40
    episode_steps: int = 4000
    loss_weighting: str = "chunk"
    """``DistillConfig.loss_weighting`` of every distillation run (``chunk`` or ``episode``)."""
    epochs: int | None = None
    """``DistillConfig.epochs`` of every distillation run (None: its default)."""
    train_episodes: int | None = None
    """``DistillConfig.train_episodes`` of every distillation run (None: every recorded episode
    each epoch)."""
    teacher_search: str = "spin"
    """``DistillConfig.teacher_search``: how a servo teacher searches (``spin`` or ``sweep``)."""
    start: str = "unity"
    """Start preset of every run's training (PPO episodes, DAgger rollouts) and evaluation."""
    stop_success: float | None = None
    """``DistillConfig.stop_success`` of every distillation run: stop its DAgger loop once a
    round's student passes this share alone (None: all ``rounds``)."""
    tbptt: int | None = None
    """``DistillConfig.tbptt`` of every distillation run (None: its default)."""
    learning_rate: float | None = None
    """``DistillConfig.learning_rate`` of every distillation run (None: its default, Adam 1e-3;
    the ``conv`` students need 1e-4 with ``cnn_norm``: docs/RESULTS.md, Exp. 2 "Session 12")."""
    randomize: tuple[str, ...] = ()
    """Robustness conditions mixed into every run's training episodes (``nav.robust``); the
    evaluation stays on the nominal ``start``."""
    cnn_pool: int = 1
    """The ``conv`` configurations' CNN pooling (``NavTrainConfig.cnn_pool``; other
    configurations ignore it): 1 the paper's full image, 2 a CPU-sized half resolution."""
    cnn_norm: bool = False
    """The ``conv`` configurations' bounded CNN features (``NavTrainConfig.cnn_norm``)."""

    def __post_init__(self) -> None:
        from gatevision.nav.env import canonical_start
        from gatevision.nav.servo import SEARCHES

        object.__setattr__(self, "start", canonical_start(self.start))
        if self.teacher_search not in SEARCHES:
            raise ValueError(f"teacher_search must be one of {SEARCHES}, got {self.teacher_search!r}")
        if self.epochs is not None and self.epochs < 1:
            raise ValueError(f"epochs must be >= 1, got {self.epochs}")
        if self.train_episodes is not None and self.train_episodes < 1:
            raise ValueError(f"train_episodes must be >= 1 (or None: all), got {self.train_episodes}")
        if self.train_episodes is not None and self.method != "distill":
            raise ValueError("train_episodes applies to --method distill")
        if self.learning_rate is not None and not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        if self.learning_rate is not None and self.method != "distill":
            raise ValueError("learning_rate applies to --method distill here (the PPO presets carry their own)")
        if self.tbptt is not None and self.tbptt < 1:
            raise ValueError(f"tbptt must be >= 1, got {self.tbptt}")
        if self.stop_success is not None and not 0.0 < self.stop_success <= 1.0:
            raise ValueError(f"stop_success must be in (0, 1], got {self.stop_success}")
        object.__setattr__(self, "randomize", tuple(self.randomize))
        if self.cnn_pool < 1:
            raise ValueError(f"cnn_pool must be >= 1, got {self.cnn_pool}")
        if self.cnn_pool != 1 and self.image_size is not None and self.which == "features" and any(
                get_feature(n).vision == "conv" for n in self.configs):
            from gatevision.features.extractors import NatureCNN

            NatureCNN(self.image_size, pool=self.cnn_pool)  # the pool must fit the image: fail before any run
        if self.randomize and self.method != "distill":
            raise ValueError("randomize applies to --method distill here (train --randomize for one PPO run)")
        if self.which not in EXPERIMENTS:
            raise ValueError(f"experiment must be one of {EXPERIMENTS}, got {self.which!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.method == "distill" and self.which != "features":
            raise ValueError("--method distill applies to 'features' (Exp. 2); the reward forms need RL")
        if self.method == "distill" and self.detector is None:
            raise ValueError("--method distill needs --detector (the students read the real detector)")
        from gatevision.nav.distill import LOSS_WEIGHTINGS

        if self.loss_weighting not in LOSS_WEIGHTINGS:
            raise ValueError(f"loss_weighting must be {' or '.join(map(repr, LOSS_WEIGHTINGS))}, "
                             f"got {self.loss_weighting!r}")
        for name in ("seeds", "steps", "episodes", "rounds", "episodes_per_round", "episode_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.configs:
            raise ValueError("an experiment needs at least one configuration")
        from gatevision.nav.train import PPO_PRESETS

        if self.preset not in PPO_PRESETS:
            raise ValueError(f"unknown PPO preset {self.preset!r}; choose from {', '.join(PPO_PRESETS)}")
        if self.which == "features":
            for n in self.configs:
                get_feature(n)
        else:
            from gatevision.nav.rewards import FORMS

            for n in self.configs:
                if n not in FORMS:
                    raise ValueError(f"unknown reward form {n!r}; choose from {', '.join(FORMS)}")

    def runs(self) -> list[tuple[str, int]]:
        return [(name, seed) for name in self.configs for seed in range(self.seeds)]

    def to_dict(self) -> dict:
        return asdict(self)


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
             "eval return (Eq. 25 of Eq. 33, per episode) | eval reward per step (Eq. 33) | train steps/s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        lines.append(f"| {name} | {r['seeds']} | {r['success_rate']:.2f} ± {r['success_rate_std']:.2f} | "
                     f"{r['q_S']:.2f} ± {r['q_S_std']:.2f} | {r['q_E']:.2f} ± {r['q_E_std']:.2f}"
                     f" | {r['q_M']:.2f} ± {r['q_M_std']:.2f} | {r['q_C']:.2f} ± {r['q_C_std']:.2f} | "
                     f"{r['spl']:.2f} ± {r['spl_std']:.2f} | {r['mean_reward']:.1f} ± {r['mean_reward_std']:.1f} | "
                     f"{r['mean_eval_return']:.1f} ± {r['mean_eval_return_std']:.1f} | "
                     f"{r['mean_eval_reward_per_step']:.3f} ± {r['mean_eval_reward_per_step_std']:.3f} | {r.get('train_steps_per_s', 0):.0f} |")
    return "\n".join(lines)


def run_history(folder: Path) -> list[dict]:
    """A run's learning curve: PPO's periodic evaluations (``eval_history.json``), or one point
    per DAgger round (``rounds.json``: recorded decisions so far, the success of the round's
    rollouts, the final imitation loss)."""
    if (folder / "eval_history.json").is_file():
        return json.loads((folder / "eval_history.json").read_text())
    if (folder / "rounds.json").is_file():
        return [{"steps": r["total_frames"], "success_rate": r["success_rate"], "loss": r["losses"][-1] if r["losses"]
                 else None} for r in json.loads((folder / "rounds.json").read_text())]
    return []


def _plot(results: dict[str, dict], histories: dict[str, list], out: Path, title: str,
          distill: bool = False) -> list[Path]:
    import matplotlib
    from matplotlib.figure import Figure

    names = list(results)
    fig = Figure(figsize=(max(5, 1.3 * len(names) + 2), 4))
    ax = fig.subplots()
    x = np.arange(len(names))
    for k, (metric, colour) in enumerate((("success_rate", "tab:green"), ("q_E", "tab:purple"), ("q_M", "tab:red"),
                                          ("q_C", "tab:gray"))):
        ax.bar(x + (k - 1.5) * 0.2, [results[n][metric] for n in names], 0.2,
               yerr=[results[n][f"{metric}_std"] for n in names], color=colour, label=metric, capsize=3)
    slanted = len(names) > 3  # long rows of names slant; a few stay centred under their bars
    ax.set_xticks(x, names, rotation=20 if slanted else 0, ha="right" if slanted else "center")
    ax.set_ylim(0, 1.05)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    bars = out / "outcomes.png"
    fig.savefig(bars, dpi=110)
    fig = Figure(figsize=(11, 4))
    ax, ax_r = fig.subplots(1, 2)
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, (name, runs) in enumerate(histories.items()):
        colour = colours[j % len(colours)]  # one colour per configuration, one line per seed
        for i, h in enumerate(runs):
            if h:
                steps = [e["steps"] for e in h]
                ax.plot(steps, [e["success_rate"] for e in h], "o-", ms=3, alpha=0.8, color=colour,
                        label=name if i == 0 else None)
                key = "loss" if distill else "mean_eval_reward_per_step"
                right = [e.get(key, None if distill else e.get("mean_eval_reward")) for e in h]
                known = [(x, r) for x, r in zip(steps, right) if r is not None]  # a round cut before training has none
                if known:
                    ax_r.plot(*zip(*known), "o-", ms=3, alpha=0.8, color=colour, label=name if i == 0 else None)
    unit = "recorded decisions (one point per DAgger round)" if distill else "environment steps"
    ax.set_xlabel(unit)
    ax.set_ylabel("success of the round's rollouts" if distill else "success rate during training (eval episodes)")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    if histories:
        ax.legend(fontsize=8)
    ax_r.set_xlabel(unit)
    ax_r.grid(alpha=0.3)
    if distill:
        ax_r.set_ylabel("imitation loss after the round's training")
        ax_r.set_yscale("log")
        ax_r.set_title("rollouts: teacher-mixed while beta > 0, then the previous student alone", fontsize=9)
    else:
        ax_r.set_ylabel("Eq. 33 reward per step (eval episodes)")
        ax_r.set_title("the common yardstick of all forms (cf. Fig. 13)", fontsize=9)
    from matplotlib.ticker import FuncFormatter

    for a in (ax, ax_r):
        a.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v / 1000:g}k"))
    fig.tight_layout()
    curves = out / "learning_curves.png"
    fig.savefig(curves, dpi=110)
    return [bars, curves]


def run_dir(out: Path, name: str, seed: int) -> Path:
    return Path(out) / name / f"seed{seed}"


def _cnn_options(cfg: ExperimentConfig, name: str) -> dict:
    """The grid's CNN options for configuration ``name``: only the ``conv`` ones have a CNN."""
    if get_feature(name).vision != "conv":
        return {}
    return {"cnn_pool": cfg.cnn_pool, "cnn_norm": cfg.cnn_norm}


def run_one(cfg: ExperimentConfig, out: str | Path, name: str, seed: int, progress: bool = False,
            threads: int | None = None) -> dict:
    """Train and evaluate one run of the grid into its own folder; resumable: a finished run
    (``final_eval.json``) is returned as it is, an interrupted one continues from its last
    checkpoint (PPO) or its last finished DAgger round."""
    from gatevision.nav.evaluate import evaluate_policy, model_policy
    from gatevision.nav.sb3 import load_controller

    folder = run_dir(Path(out), name, seed)
    done = folder / "final_eval.json"
    if done.exists():
        return json.loads(done.read_text())
    if cfg.method == "distill":
        from gatevision.nav.distill import DistillConfig, chosen_student, distill

        dcfg = DistillConfig(features=name, teacher=cfg.teacher, detector=cfg.detector, rounds=cfg.rounds,
                             episodes_per_round=cfg.episodes_per_round, seed=seed, minutes=cfg.max_minutes,
                             image_size=cfg.image_size, episode_steps=cfg.episode_steps,
                             loss_weighting=cfg.loss_weighting, teacher_search=cfg.teacher_search, start=cfg.start,
                             stop_success=cfg.stop_success, randomize=cfg.randomize,
                             **_cnn_options(cfg, name),
                             **({} if cfg.epochs is None else {"epochs": cfg.epochs}),
                             **({} if cfg.tbptt is None else {"tbptt": cfg.tbptt}),
                             **({} if cfg.train_episodes is None else {"train_episodes": cfg.train_episodes}),
                             **({} if cfg.learning_rate is None else {"learning_rate": cfg.learning_rate}))
        summary = distill(dcfg, folder, resume=(folder / "distill_config.json").exists(), progress=progress)
        model, scfg = load_controller(chosen_student(folder))
        rate = summary["frames"] / max(summary["minutes"] * 60, 1e-9)
    else:
        from gatevision.nav.train import PPO_PRESETS, NavTrainConfig, train_controller

        ppo = replace(PPO_PRESETS[cfg.preset], total_steps=cfg.steps, max_minutes=cfg.max_minutes,
                      eval_every=max(cfg.steps // 5, 1))
        from gatevision.nav.env import NavEnvConfig

        rewards_grid = cfg.which == "rewards"
        env = NavEnvConfig(image_size=cfg.image_size or 416, start=cfg.start,
                           **({"reward_form": name} if rewards_grid else {}))
        features = ("oracle-bb" if cfg.detector is None else "bbox") if rewards_grid else name
        tcfg = NavTrainConfig(features=features, detector=cfg.detector, ppo=ppo, seed=seed, env=env,
                              **_cnn_options(cfg, features))
        summary = train_controller(tcfg, folder, resume=True, progress=progress, threads=threads)
        model, scfg = load_controller(folder / "best.zip")
        rate = summary["steps_per_s"]
    row = evaluate_policy(model_policy(model), scfg, episodes=cfg.episodes, seed=cfg.eval_seed,
                          start=cfg.start)["summary"]
    row["train_steps_per_s"] = rate
    done.write_text(json.dumps(row, indent=2) + "\n")
    return row


def _run_task(cfg_dict: dict, out: str, name: str, seed: int) -> dict:
    """One run as a Ray task (one CPU: torch keeps one thread)."""
    import torch

    torch.set_num_threads(1)
    cfg = config_from_dict(ExperimentConfig, cfg_dict)
    return {"name": name, "seed": seed, "row": run_one(cfg, out, name, seed, threads=1)}


def run_experiment(cfg: ExperimentConfig, out: str | Path | None = None, *, progress: bool = True,
                   ray: str | None = None, ray_retries: int = 2, cpus_per_run: int | None = None) -> dict:
    """Run every (configuration, seed) of ``cfg`` that is not finished yet, in this process
    or as Ray tasks (``ray``: an address or ``"local"``; each task retried ``ray_retries``
    times), then write the table, plots and report (:func:`summarize`). Failed runs are
    listed in ``failures.json`` and the report; rerunning the command resumes them."""
    from gatevision import raykit

    raykit.check_retries(ray_retries)
    out = Path(out or f"runs/exp-{cfg.which}")
    out.mkdir(parents=True, exist_ok=True)
    (out / "experiment.json").write_text(json.dumps(cfg.to_dict(), indent=2) + "\n")
    todo = [(n, s) for n, s in cfg.runs() if not (run_dir(out, n, s) / "final_eval.json").exists()]
    failures: list[dict] = []
    t0 = time.perf_counter()
    if ray is not None and todo:
        from gatevision import raykit

        cpus = cpus_per_run or (2 if cfg.method == "distill" else 1)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), unit="run", desc=f"experiment {cfg.which} (ray)", dynamic_ncols=True)
        with raykit.session(ray) as rayx:
            task = rayx.remote(num_cpus=cpus, max_retries=ray_retries, retry_exceptions=True)(_run_task)
            futures = {task.remote(cfg.to_dict(), str(out), n, s): (n, s) for n, s in todo}
            _, errors = raykit.wait_all(rayx, list(futures), bar)
        if bar:
            bar.close()
        failures = [{"name": futures[f][0], "seed": futures[f][1], "error": str(e).splitlines()[-1][:500]}
                    for f, e in errors]
    else:
        for n, s in todo:
            try:
                run_one(cfg, out, n, s, progress=progress)
            except (KeyboardInterrupt, ValueError, FileNotFoundError):
                raise
            except Exception as exc:  # noqa: BLE001  (reported, and the other runs go on)
                failures.append({"name": n, "seed": s, "error": f"{type(exc).__name__}: {exc}"[:500]})
    (out / "failures.json").write_text(json.dumps(failures, indent=2) + "\n")
    result = summarize(out)
    result["wall_s"] = time.perf_counter() - t0
    result["failures"] = failures
    return result


def summarize(out: str | Path) -> dict:
    """(Re)build the table, plots and report of the experiment in ``out`` from its run
    folders: any time, also while runs are going on or after some failed."""
    out = Path(out)
    meta = out / "experiment.json"
    if not meta.is_file():
        raise FileNotFoundError(f"{str(meta)!r} does not exist: {str(out)!r} is not an experiment folder")
    d = json.loads(meta.read_text())
    cfg = config_from_dict(ExperimentConfig, d)
    results, histories, missing, per_run = {}, {}, [], []
    for name in cfg.configs:
        rows, hist = [], []
        for seed in range(cfg.seeds):
            folder = run_dir(out, name, seed)
            if not (folder / "final_eval.json").exists():
                missing.append(f"{name}/seed{seed}")
                continue
            rows.append(json.loads((folder / "final_eval.json").read_text()))
            per_run.append(run_row(folder, name, seed, rows[-1]))
            hist.append(run_history(folder))
        if rows:
            results[name] = {**aggregate(rows), "train_steps_per_s": float(np.mean([r["train_steps_per_s"]
                                                                                   for r in rows]))}
            histories[name] = hist
    text = table(results) if results else "(no finished runs yet)"
    failures = json.loads((out / "failures.json").read_text()) if (out / "failures.json").exists() else []
    if cfg.method == "distill":
        text = text.replace("train steps/s", "recorded decisions/s")
        title = "Exp. 2: features (DAgger students, real detector)"
        intro = (f"# Experiment: features by distillation\n\nTeacher `{cfg.teacher}`, {cfg.seeds} seeds x "
                 f"{cfg.rounds} DAgger rounds x {cfg.episodes_per_round} episodes; {cfg.episodes} evaluation "
                 f"episodes per run (seeds {cfg.eval_seed}...) with the real detector (mean ± std over seeds).")
    else:
        title = f"Exp. {'1: reward forms' if cfg.which == 'rewards' else '2: features'}"
        intro = (f"# Experiment: {cfg.which}\n\n{cfg.seeds} seeds x {cfg.steps} steps ({cfg.preset} preset), "
                 f"{cfg.episodes} evaluation episodes per run (seeds {cfg.eval_seed}...; mean ± std over seeds).")
    figures = _plot(results, histories, out, title, distill=cfg.method == "distill") if results else []
    notes = ""
    if missing:
        notes += f"\n\nNot finished ({len(missing)}): {', '.join(missing)}."
    if failures:
        notes += "\n\nFailed (rerun the command to resume them):\n" + "\n".join(
            f"- {f['name']}/seed{f['seed']}: {f['error']}" for f in failures)
    runs_text = ("\n\nEvery run (the spread behind the means):\n\n" + runs_table(per_run)) if per_run else ""
    report = out / "report.md"
    report.write_text(f"{intro}\n\n{text}{notes}{runs_text}\n\n"
                      + "\n".join(f"![{f.stem}]({f.name})" for f in figures) + "\n")
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    (out / "runs.json").write_text(json.dumps(per_run, indent=2) + "\n")
    return {"table": text, "report": str(report), "results": results, "missing": missing, "runs": per_run}


def run_row(folder: Path, name: str, seed: int, row: dict) -> dict:
    """One finished run's line of the per-run table: its evaluation and what its folder says
    about the training (minutes; the chosen DAgger round or the PPO run's steps)."""
    summary = json.loads((folder / "summary.json").read_text()) if (folder / "summary.json").is_file() else {}
    minutes = summary.get("minutes")
    if "rounds_done" in summary:  # a distillation run
        best = summary.get("best_round")
        chosen = (f"round {best} of {summary['rounds_done']}" if best is not None
                  else f"last round ({summary['rounds_done']})")
        rounds_file = folder / "rounds.json"
        if rounds_file.is_file():  # this process's clock restarts on --resume; the rounds' own times add up
            rounds = json.loads(rounds_file.read_text())
            minutes = sum(r["rollout_s"] + r["train_s"] for r in rounds) / 60
            if best is not None:
                upto = sum(r["rollout_s"] + r["train_s"] for r in rounds if r["round"] <= best) / 60
                chosen += f" (trained after {upto:.1f} min)"
    else:
        chosen = f"best of {summary['steps']} steps" if "steps" in summary else "?"
        if summary.get("steps_per_s"):  # a resumed run's summary times only its last session
            minutes = summary["steps"] / summary["steps_per_s"] / 60
    return {"configuration": name, "seed": seed, "success_rate": row["success_rate"], "spl": row["spl"],
            "timeouts": row.get("timeouts"), "q_C": row["q_C"], "episodes": row["episodes"],
            "minutes": minutes, "chosen": chosen}


def runs_table(per_run: list[dict]) -> str:
    lines = ["| configuration | seed | success | SPL | timeouts | q_C | training minutes | model |",
             "|---|---|---|---|---|---|---|---|"]
    for r in per_run:
        minutes = f"{r['minutes']:.1f}" if r["minutes"] is not None else "?"
        lines.append(f"| {r['configuration']} | {r['seed']} | {r['success_rate']:.2f} ({r['episodes']} episodes) | "
                     f"{r['spl']:.2f} | {r['timeouts']} | {r['q_C']:.2f} | {minutes} | {r['chosen']} |")
    lines.append("\nTraining minutes: a DAgger run's rounds' rollout and training times added up; a PPO run's "
                 "steps at its last training session's steps/s (a resumed run's earlier sessions are not timed).")
    return "\n".join(lines)
