"""``gatevision-nav``: features | train | eval | experiment."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from gatevision import raykit
from gatevision.features.registry import FEATURES, get_feature
from gatevision.nav.env import START_CHOICES, NavEnvConfig
from gatevision.nav.evaluate import format_table
from gatevision.nav.rewards import FORMS


def _shipped_detector(features: str | None, detector: str | None) -> str | None:
    """``--detector`` omitted for features that need one: the shipped detector, if any."""
    if detector is None and features and get_feature(features).needs_detector:
        from gatevision import weights

        if "detector" in weights.available():
            return str(weights.path("detector"))
    return detector


def _model_path(model: str | None) -> str | None:
    """``--model`` may name a shipped controller (bbox, basic-bb, teacher) instead of a file."""
    from gatevision import weights

    if model and not Path(model).exists() and model in weights.SHIPPED:
        return str(weights.path(model))
    return model


def _features(argv) -> int:
    p = argparse.ArgumentParser(prog="gatevision-nav features", description="List the feature configurations "
                                "(Table 6) with their layers and input sizes.")
    p.add_argument("--detector", default=None, help="detector (.onnx/.pt) whose tap sizes to report")
    args = p.parse_args(argv)
    sizes = {}
    if args.detector:
        from gatevision.tinyyolo.runtime import GateDetector

        det = GateDetector(args.detector)
        import numpy as np

        sizes = {k: int(np.prod(v)) for k, v in det.tap_shapes.items()}
    print(f"{'name':<12} {'vision':<7} {'box':<4} {'vision FC':<12} {'DP FC':<20} {'input size':<11} description")
    for name, s in FEATURES.items():
        size = s.input_size(sizes or None)
        print(f"{name:<12} {s.vision:<7} {'yes' if s.reads_box else 'no':<4} "
              f"{str(list(s.vision_fc)):<12} {str(list(s.dp_fc)):<20} {str(size):<11} {s.description}")
    return 0


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--features", default=None, help=f"feature configuration: {', '.join(FEATURES)}")
    p.add_argument("--detector", default=None, help="detector file (.onnx or .pt) for detector-based features "
                   "(default: the shipped weights/detector.onnx)")
    p.add_argument("--start", choices=START_CHOICES, default=None, help="start preset")
    p.add_argument("--image-size", type=int, default=None, help="camera image size when images are needed")
    p.add_argument("--camera", choices=("square", "paper"), default=None,
                   help="square: a square 62-deg view (default); paper: the paper's 16:9 sensor squeezed into the "
                        "square image (93.8 deg horizontal); the detector must have been trained on the same camera")


def train_parser() -> argparse.ArgumentParser:
    from gatevision.nav.train import PPO_PRESETS

    p = argparse.ArgumentParser(prog="gatevision-nav train", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="Train a RecurrentPPO (LSTM) controller with the chosen visual features.")
    _add_common(p)
    p.add_argument("--out", default=None, help="run folder (default runs/nav-<features>)")
    p.add_argument("--preset", choices=sorted(PPO_PRESETS), default="paper",
                   help="paper: Table 3; cpu: tuned for 2 cores (30 min); tiny: smoke tests")
    p.add_argument("--reward", choices=FORMS, default="complex", help="training reward form (Eq. 28-32)")
    p.add_argument("--steps", type=int, help="total environment steps")
    p.add_argument("--envs", type=int, help="parallel environments")
    p.add_argument("--lstm", type=int, help="LSTM state size")
    p.add_argument("--n-steps", type=int, help="steps per env per rollout")
    p.add_argument("--minibatches", type=int, help="minibatches per rollout")
    p.add_argument("--epochs", type=int, help="PPO epochs per rollout")
    p.add_argument("--lr", type=float, help="learning rate (constant)")
    p.add_argument("--ent-coef", type=float, help="entropy coefficient")
    p.add_argument("--gamma", type=float, help="discount factor")
    p.add_argument("--max-minutes", type=float, help="stop after this many minutes")
    p.add_argument("--eval-every", type=int, help="steps between evaluations/checkpoints")
    p.add_argument("--eval-episodes", type=int, help="episodes per evaluation")
    p.add_argument("--box-noise", choices=("none", "measured"), default="none",
                   help="detector-error model on the oracle box (oracle-bb only)")
    p.add_argument("--episode-steps", type=int, default=4000, help="L_episode in physics steps")
    p.add_argument("--critic", choices=("shared", "privileged"), default="shared",
                   help="privileged: asymmetric actor-critic, the critic reads the oracle box and the vehicle's "
                        "gate-frame state, the actor only its configuration's input")
    p.add_argument("--init-from", default=None,
                   help="controller .zip whose matching parameters start the model (e.g. a distilled student)")
    p.add_argument("--randomize", nargs="+", default=None, metavar="CONDITION",
                   help="domain randomization: each episode draws one of these robustness-suite conditions (or "
                        "none): current, current-varying, thruster-gain, latency, actuator-noise, imu, frame-drop, "
                        "murky, low-light, far-gate, obstacle")
    p.add_argument("--protocol", choices=("seeded", "paper"), default="seeded",
                   help="model selection: seeded = --eval-episodes seeded episodes, best success rate; paper = "
                        "Sec. 4.2: 200 test decisions in each of 12 envs, best summed reward R_bar (Eq. 25), and "
                        "the best model run 5 times with forced resets at the end (final_paper.json)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--overwrite", action="store_true", help="start again in a folder holding a run")
    p.add_argument("--no-progress", action="store_true")
    return p


def config_from_args(args):
    from gatevision.features.adapter import BoxNoise
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig

    ppo = PPO_PRESETS[args.preset]
    kw = {k: v for k, v in (("total_steps", args.steps), ("n_envs", args.envs), ("lstm_hidden", args.lstm),
                            ("n_steps", args.n_steps), ("n_minibatches", args.minibatches), ("n_epochs", args.epochs),
                            ("learning_rate", args.lr), ("ent_coef", args.ent_coef), ("gamma", args.gamma),
                            ("max_minutes", args.max_minutes), ("eval_every", args.eval_every),
                            ("eval_episodes", args.eval_episodes)) if v is not None}
    ppo = replace(ppo, **kw)
    features = args.features or "bbox"
    get_feature(features)
    from gatevision.nav.robust import randomization

    env = NavEnvConfig(reward_form=args.reward, start=args.start or "unity", image_size=args.image_size or 416,
                       episode_steps=args.episode_steps, camera=args.camera or "square",
                       randomize=randomization(args.randomize) if args.randomize else ())
    return NavTrainConfig(features=features, detector=args.detector, env=env,
                          box_noise=BoxNoise.measured() if args.box_noise == "measured" else BoxNoise(),
                          ppo=ppo, seed=args.seed, critic=args.critic, init_from=args.init_from, protocol=args.protocol)


def _train(argv) -> int:
    from gatevision.nav.train import train_controller

    args = train_parser().parse_args(argv)
    args.detector = _shipped_detector(args.features or "bbox", args.detector)
    args.init_from = _model_path(args.init_from)
    cfg = config_from_args(args)
    out = args.out or f"runs/nav-{cfg.features}"
    summary = train_controller(cfg, out, resume=args.resume, overwrite=args.overwrite, progress=not args.no_progress)
    print(json.dumps(summary, indent=2, default=float))
    return 0


def eval_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gatevision-nav eval", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="Evaluate a trained controller (--model) or the visual-servo baseline "
                                            "(--policy servo) on seeded episodes: q_S, q_E, q_M, q_C, rewards, SPL.")
    _add_common(p)
    p.add_argument("--model", default=None, help="controller .zip (it carries its own features configuration) or a "
                   "shipped name: bbox, basic-bb, teacher")
    p.add_argument("--pilot", default=None, help="an exported pilot .onnx (gatevision-nav export) instead of --model")
    p.add_argument("--policy", choices=("model", "servo"), default="model")
    p.add_argument("--episodes", type=int, default=None, help="episodes (default 100; --suite: 30 per cell)")
    p.add_argument("--seed", type=int, default=None, help="first episode seed (default 1000; --suite: 300000)")
    p.add_argument("--envs", type=int, default=2, help="envs stepped side by side (one detector call per step)")
    p.add_argument("--out", default=None, help="folder for metrics JSON and plots (default: beside the model)")
    p.add_argument("--name", default=None, help="label in tables and plots")
    p.add_argument("--video", default=None, help="also write the first episode's top view to this .gif/.mp4")
    raykit.add_argument(p, "spread the episodes over actors")
    p.add_argument("--ray-actors", type=int, default=2, help="Ray actors, each with --envs envs and its own detector")
    p.add_argument("--suite", choices=("robust",), default=None,
                   help="robust: every --controllers on every named condition of the robustness suite "
                        "(currents, latency, murky water, detector faults, ...; see gatevision.nav.robust)")
    p.add_argument("--controllers", nargs="+", default=None,
                   help="--suite: controllers to compare: 'servo', shipped names (bbox, basic-bb, teacher), "
                        "controller .zip files or pilot .onnx files (default: servo and the shipped students)")
    p.add_argument("--conditions", nargs="+", default=None, help="--suite: a subset of the conditions (default: all)")
    p.add_argument("--protocol", choices=("seeded", "paper"), default="seeded",
                   help="seeded: --episodes seeded episodes; paper: the paper's final evaluation (Sec. 4.2), 5 runs "
                        "of 200 decisions in each of 12 envs from forced resets, R_bar (Eq. 25) with its spread")
    p.add_argument("--success-region", choices=("strict", "paper"), default="strict",
                   help="strict: the opening shrunk by 0.10 m; paper: the Unity project's 4.0 x 2.5 m target")
    return p


def run_eval(args) -> dict:
    from gatevision.nav import plots

    args.episodes = 100 if args.episodes is None else args.episodes
    args.seed = 1000 if args.seed is None else args.seed
    from gatevision.nav.evaluate import PolicySpec, evaluate_policy, evaluate_ray, model_policy, servo_policy
    from gatevision.nav.train import NavTrainConfig

    args.model = _model_path(args.model)
    if args.policy == "servo" or args.features:
        args.detector = _shipped_detector(args.features or "oracle-bb", args.detector)
    pilot = None
    if args.pilot:
        from gatevision.pilot import PilotPolicy

        pilot = PilotPolicy(args.pilot)
        cfg = NavTrainConfig.from_dict(pilot.config)
    elif args.policy == "model":
        from gatevision.nav.sb3 import load_controller

        if not args.model:
            raise ValueError("--model is required with --policy model")
        model, cfg = load_controller(args.model, device="cpu")
        if args.features:
            trained, wanted = cfg.spec, get_feature(args.features)
            if trained.dp_fc != wanted.dp_fc or trained.vision_fc != wanted.vision_fc or (
                    trained.reads_pixels != wanted.reads_pixels):
                raise ValueError(f"the model was trained on {cfg.features!r}, whose inputs differ from {args.features!r}")
            cfg = replace(cfg, features=args.features)
    else:
        cfg = NavTrainConfig(features=args.features or "oracle-bb", detector=args.detector)
    if args.camera and (pilot is not None or args.policy == "model") and args.camera != cfg.camera:
        raise ValueError(f"camera mismatch: the controller was trained with the {cfg.camera!r} camera, not "
                         f"--camera {args.camera}")
    if args.detector is not None:
        cfg = replace(cfg, detector=args.detector)
    cfg = cfg.with_env(**{k: v for k, v in (("start", args.start), ("image_size", args.image_size),
                                            ("camera", args.camera)) if v is not None})
    if pilot is not None:
        def make_policy(n):
            pilot.state = None
            return pilot.step
    elif args.policy == "model":
        make_policy = lambda n: model_policy(model)  # noqa: E731  (fresh LSTM state per run)
    else:
        make_policy = servo_policy
    name = args.name or (f"pilot:{cfg.features}" if pilot else f"{args.policy}:{cfg.features}")
    overrides = {"success_region": args.success_region} if args.success_region != "strict" else None
    if args.protocol == "paper":
        if args.ray is not None:
            raise ValueError("--protocol paper runs its 12 envs in one process; leave out --ray")
        from gatevision.nav.evaluate import evaluate_paper_protocol

        result = evaluate_paper_protocol(make_policy, cfg, seed=args.seed, env_overrides=overrides)
        name += " (paper protocol)"
    elif args.ray is not None:
        if overrides:
            raise ValueError("--success-region paper is not available with --ray")
        spec = PolicySpec("pilot", args.pilot) if pilot else PolicySpec(args.policy, args.model)
        result = evaluate_ray(spec, cfg, episodes=args.episodes, seed=args.seed, actors=args.ray_actors,
                              n_envs=args.envs, address=args.ray, progress=True)
    else:
        result = evaluate_policy(make_policy(args.envs), cfg, episodes=args.episodes, seed=args.seed,
                                 n_envs=args.envs, env_overrides=overrides)
    source = args.pilot or args.model
    out = Path(args.out or (Path(source).parent if source else f"runs/eval-{args.policy}-{cfg.features}"))
    out.mkdir(parents=True, exist_ok=True)
    tag = name.replace(":", "_").replace("/", "_").replace(" (paper protocol)", "_paper-protocol")
    if args.success_region != "strict":
        tag += "_paper-region"
    summary = {"name": name, "features": cfg.features, "start": cfg.start, "success_region": args.success_region,
               **result["summary"]}
    (out / f"eval_{tag}.json").write_text(json.dumps({"summary": summary, "episodes": [
        {k: v for k, v in e.items() if k not in ("path", "velocity")} for e in result["episodes"]]}, indent=2) + "\n")
    plots.paths(result["episodes"], out / f"paths_{tag}.png", title=f"{name} ({cfg.start} start)")
    plots.outcome_bars({name: summary}, out / f"outcomes_{tag}.png")
    summary["files"] = {"json": str(out / f"eval_{tag}.json"), "paths": str(out / f"paths_{tag}.png")}
    if args.video:
        _video(cfg, make_policy(1), args.seed, args.video)
        summary["files"]["video"] = args.video
    return summary


def _video(cfg, policy, seed: int, path: str) -> None:
    import numpy as np

    from gatevision.features.adapter import ObservationAdapter
    from gatevision.nav.env import GateNavEnv
    from gatevision.nav.render import write_video

    env = GateNavEnv(cfg.env_config(), render_mode="rgb_array")
    adapter = ObservationAdapter(cfg.spec, env.observation_space, cfg.detector, camera=cfg.camera)
    obs, _ = env.reset(seed=seed)
    frames, start, done = [env.render()], np.array([True]), False
    while not done:
        batch = {k: v[None] for k, v in obs.items()}
        action = policy(adapter(batch), start)[0]
        start = np.array([False])
        obs, _, terminated, truncated, _ = env.step(action)
        frames.append(env.render())
        done = terminated or truncated
    env.close()
    write_video(frames, path)


def _suite_controllers(names: list[str] | None, detector: str | None, image_size: int | None) -> dict:
    """name -> (make_policy, NavTrainConfig) for the robustness suite; every controller reads
    the real detector (the servo its box)."""
    from gatevision import weights
    from gatevision.nav.evaluate import model_policy, servo_policy
    from gatevision.nav.sb3 import load_controller
    from gatevision.nav.train import NavTrainConfig

    if names is None:
        names = ["servo"] + [n for n in ("bbox", "basic-bb") if n in weights.available()]
    out = {}
    for name in names:
        if name == "servo":
            det = _shipped_detector("bbox", detector)
            if det is None:
                raise ValueError("the servo needs a detector: pass --detector (no shipped detector found)")
            if image_size is None:
                from gatevision.tinyyolo.runtime import GateDetector

                image_size = GateDetector(det).input_size
            out[name] = (servo_policy, NavTrainConfig(features="bbox", detector=det,
                                                      env=NavEnvConfig(image_size=image_size)))
        elif name.endswith(".onnx"):
            from gatevision.pilot import PilotPolicy

            pilot = PilotPolicy(name)
            cfg = NavTrainConfig.from_dict(pilot.config)
            out[f"pilot:{Path(name).stem}"] = (lambda n, p=pilot: (setattr(p, "state", None), p.step)[1],
                                               replace(cfg, detector=detector or cfg.detector))
        else:
            model, cfg = load_controller(_model_path(name), device="cpu")
            if not cfg.spec.needs_detector:
                raise ValueError(f"{name!r} reads {cfg.features!r}, not the detector: the suite evaluates deployable "
                                 f"controllers (the oracle box is not available on a robot)")
            out[Path(name).stem if name.endswith(".zip") else name] = (
                lambda n, m=model: model_policy(m), replace(cfg, detector=detector or cfg.detector))
    return out


def _eval(argv) -> int:
    args = eval_parser().parse_args(argv)
    if args.suite:
        from gatevision.nav.robust import run_suite

        controllers = _suite_controllers(args.controllers, args.detector, args.image_size)
        result = run_suite(controllers, args.out or "runs/robust", conditions=args.conditions,
                           episodes=args.episodes or 30, seed=300_000 if args.seed is None else args.seed,
                           n_envs=args.envs, progress=True)
        print(result["table"])
        print(f"report: {result['report']}")
        return 0
    summary = run_eval(args)
    print(format_table([summary]))
    print(json.dumps(summary["files"], indent=2))
    return 0


def _experiment(argv) -> int:
    from gatevision.nav.experiments import CPU_FEATURES, ExperimentConfig, run_experiment, summarize

    d = ExperimentConfig()
    p = argparse.ArgumentParser(prog="gatevision-nav experiment", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="Exp. 1 (rewards: the four reward forms) or Exp. 2 (features: Table 6 "
                                            "configurations) over several seeds: one table (mean and spread) and plots. "
                                            "Every (configuration, seed) run has its own folder and resumes; rerun the "
                                            "same command to finish a killed grid, or --table-only to rebuild the table.")
    p.add_argument("which", choices=("rewards", "features"))
    p.add_argument("--method", choices=("ppo", "distill"), default=d.method,
                   help="ppo: RecurrentPPO per run; distill: DAgger students of one shared --teacher (features only)")
    p.add_argument("--teacher", default=d.teacher, help="teacher of --method distill: a controller .zip or 'servo'")
    p.add_argument("--rounds", type=int, default=d.rounds, help="DAgger rounds per run (--method distill)")
    p.add_argument("--episodes-per-round", type=int, default=d.episodes_per_round,
                   help="DAgger episodes per round (--method distill)")
    p.add_argument("--episode-steps", type=int, default=d.episode_steps, help="L_episode in physics steps (--method distill)")
    p.add_argument("--features", nargs="+", default=list(CPU_FEATURES), help="configurations for 'features'")
    p.add_argument("--rewards", nargs="+", default=list(FORMS), choices=FORMS, help="forms for 'rewards'")
    p.add_argument("--detector", default=None, help="detector for detector-based features")
    p.add_argument("--seeds", type=int, default=d.seeds, help="training seeds per configuration")
    p.add_argument("--preset", default=d.preset, help="PPO preset of every run")
    p.add_argument("--steps", type=int, default=d.steps, help="environment steps per run")
    p.add_argument("--max-minutes", type=float, default=None, help="wall-time limit per run")
    p.add_argument("--episodes", type=int, default=d.episodes, help="evaluation episodes per run")
    p.add_argument("--eval-seed", type=int, default=d.eval_seed, help="first evaluation episode seed")
    p.add_argument("--image-size", type=int, default=None, help="camera size for image-based features")
    p.add_argument("--out", default=None, help="experiment folder (default runs/exp-<which>)")
    p.add_argument("--table-only", action="store_true",
                   help="only rebuild the table, plots and report from the run folders in --out")
    raykit.add_argument(p, "run every (configuration, seed) as a task")
    p.add_argument("--ray-retries", type=int, default=2, help="retries of a failed Ray task")
    p.add_argument("--cpus-per-run", type=int, default=None, help="CPUs Ray reserves per run (default: 1 for ppo, 2 "
                   "for distill)")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    out = args.out or f"runs/exp-{args.which}"
    if args.table_only:
        result = summarize(out)
    else:
        detector = _shipped_detector("bbox" if args.which == "features" else None, args.detector)
        teacher = args.teacher if args.teacher == "servo" else _model_path(args.teacher)
        cfg = ExperimentConfig(which=args.which, method=args.method,
                               configs=tuple(args.rewards if args.which == "rewards" else args.features),
                               seeds=args.seeds, preset=args.preset, steps=args.steps, max_minutes=args.max_minutes,
                               episodes=args.episodes, eval_seed=args.eval_seed, detector=detector,
                               image_size=args.image_size, teacher=teacher, rounds=args.rounds,
                               episodes_per_round=args.episodes_per_round, episode_steps=args.episode_steps)
        result = run_experiment(cfg, out, progress=not args.no_progress, ray=args.ray, ray_retries=args.ray_retries,
                                cpus_per_run=args.cpus_per_run)
    print(result["table"])
    print(f"report: {result['report']}")
    if result.get("failures"):
        print(f"gatevision-nav: {len(result['failures'])} runs failed (see {out}/failures.json); rerun to resume them",
              file=sys.stderr)
        return 1
    return 0


def _export(argv) -> int:
    p = argparse.ArgumentParser(prog="gatevision-nav export", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="Export a controller .zip's actor to ONNX for the robot: LSTM state as "
                                            "explicit inputs/outputs (dynamic batch), deterministic action, the "
                                            "features configuration in the metadata (gatevision.pilot.GatePilot runs "
                                            "it without SB3). Checks parity with SB3's predict over a whole episode.")
    p.add_argument("--model", required=True, help="controller .zip (or a shipped name: bbox, basic-bb, teacher)")
    p.add_argument("--out", required=True, help="pilot .onnx to write")
    p.add_argument("--detector", default=None, help="detector for the parity episode (default: the model's own)")
    p.add_argument("--seed", type=int, default=1000, help="seed of the parity episode")
    args = p.parse_args(argv)
    from gatevision.nav.export import check_parity
    from gatevision.nav.sb3 import export_pilot

    args.model = _model_path(args.model)
    info = export_pilot(args.model, args.out)
    info["parity"] = check_parity(args.model, args.out, seed=args.seed, detector=args.detector)
    print(json.dumps(info, indent=2))
    if info["parity"]["max_abs_diff"] > 1e-5:
        print(f"gatevision-nav: error: pilot differs from the model by {info['parity']['max_abs_diff']:.2e} (> 1e-5)",
              file=sys.stderr)
        return 1
    return 0


def distill_parser() -> argparse.ArgumentParser:
    from gatevision.nav.distill import DistillConfig

    d = DistillConfig()
    p = argparse.ArgumentParser(prog="gatevision-nav distill", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="DAgger: distill a privileged teacher (a controller .zip reading the oracle "
                                            "box, or 'servo') into a vision student for --features, on the student's "
                                            "own rollouts with the real detector in the loop. Writes student.zip, a "
                                            "normal controller for eval, train --init-from and export.")
    p.add_argument("--features", default=d.features, help=f"the student's configuration: {', '.join(FEATURES)}")
    p.add_argument("--teacher", default=d.teacher, help="controller .zip (e.g. an oracle-bb policy) or 'servo'")
    p.add_argument("--detector", default=None, help="detector .onnx the student reads (sets the camera size)")
    p.add_argument("--out", default=None, help="run folder (default runs/distill-<features>)")
    p.add_argument("--rounds", type=int, default=d.rounds, help="DAgger rounds")
    p.add_argument("--episodes-per-round", type=int, default=d.episodes_per_round, help="episodes rolled out per round")
    p.add_argument("--beta-first", type=float, default=d.beta_first, help="teacher-mixing probability, first round")
    p.add_argument("--beta-last", type=float, default=d.beta_last, help="teacher-mixing probability after the decay")
    p.add_argument("--beta-rounds", type=int, default=d.beta_rounds,
                   help="rounds over which beta decays linearly to --beta-last (later rounds: the student alone)")
    p.add_argument("--epochs", type=int, default=d.epochs, help="passes over the aggregate per round")
    p.add_argument("--batch-episodes", type=int, default=d.batch_episodes, help="episodes per minibatch")
    p.add_argument("--tbptt", type=int, default=d.tbptt, help="decisions per truncated-BPTT chunk")
    p.add_argument("--lr", type=float, default=d.learning_rate, help="Adam learning rate")
    p.add_argument("--lstm", type=int, default=d.lstm_hidden, help="student LSTM size")
    p.add_argument("--envs", type=int, default=d.n_envs, help="envs rolled out side by side (subprocesses)")
    p.add_argument("--minutes", type=float, default=None, help="safety cap on wall time")
    p.add_argument("--start", choices=START_CHOICES, default=d.start, help="start preset of the rollouts")
    p.add_argument("--image-size", type=int, default=None, help="camera size (default: the detector's input size)")
    p.add_argument("--camera", choices=("square", "paper"), default=d.camera,
                   help="the env's camera; the detector must have been trained on the same camera")
    p.add_argument("--validation-episodes", type=int, default=d.validation_episodes,
                   help="after each round, the student alone on this many seeded episodes; the best round is kept "
                        "as best_student.zip (0: off)")
    p.add_argument("--randomize", nargs="+", default=list(d.randomize), metavar="CONDITION",
                   help="domain randomization of the rollouts: each episode draws one of these robustness-suite "
                        "conditions (or none), e.g. current latency murky")
    p.add_argument("--episode-steps", type=int, default=d.episode_steps, help="L_episode in physics steps")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--resume", action="store_true", help="continue the run in --out (finished rounds are kept)")
    p.add_argument("--overwrite", action="store_true", help="start again in a folder holding a run")
    p.add_argument("--no-progress", action="store_true")
    return p


def _distill(argv) -> int:
    from gatevision.nav.distill import DistillConfig, distill

    args = distill_parser().parse_args(argv)
    args.detector = _shipped_detector(args.features, args.detector)
    if args.teacher != "servo":
        args.teacher = _model_path(args.teacher)
    cfg = DistillConfig(features=args.features, teacher=args.teacher, detector=args.detector, rounds=args.rounds,
                        episodes_per_round=args.episodes_per_round, beta_first=args.beta_first,
                        beta_last=args.beta_last, beta_rounds=args.beta_rounds, epochs=args.epochs, batch_episodes=args.batch_episodes,
                        tbptt=args.tbptt, learning_rate=args.lr, lstm_hidden=args.lstm, n_envs=args.envs,
                        minutes=args.minutes, seed=args.seed, start=args.start, image_size=args.image_size,
                        episode_steps=args.episode_steps, camera=args.camera, randomize=tuple(args.randomize),
                        validation_episodes=args.validation_episodes)
    summary = distill(cfg, args.out or f"runs/distill-{cfg.features}", resume=args.resume, overwrite=args.overwrite,
                      progress=not args.no_progress)
    print(json.dumps(summary, indent=2, default=float))
    return 0


COMMANDS = {"features": _features, "train": _train, "distill": _distill, "eval": _eval, "export": _export,
            "experiment": _experiment}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        print("usage: gatevision-nav {features,train,distill,eval,experiment} [--help]\n\n"
              "  features    list the visual feature configurations (Table 6)\n"
              "  train       train a RecurrentPPO controller (e.g. --features basic-bb --detector det.onnx)\n"
              "  distill     DAgger: a privileged teacher -> a vision student (e.g. --features basic-bb)\n"
              "  eval        evaluate a controller, an exported pilot or the servo baseline on seeded episodes\n"
              "  export      a controller .zip -> an onboard pilot .onnx (LSTM state explicit)\n"
              "  experiment  Exp. 1 (rewards) or Exp. 2 (features) over several seeds", file=sys.stderr)
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    try:
        return COMMANDS[argv[0]](argv[1:])
    except (ValueError, FileNotFoundError, FileExistsError, RuntimeError) as exc:
        print(f"gatevision-nav: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
