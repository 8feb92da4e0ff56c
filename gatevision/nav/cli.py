"""``gatevision-nav``: features | train | eval | experiment."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from gatevision import cliconf, raykit
from gatevision.features.registry import FEATURES, get_feature
from gatevision.nav.env import START_CHOICES
from gatevision.nav.evaluate import format_table
from gatevision.nav.rewards import FORMS
from gatevision.nav.servo import SEARCHES, SERVO_POLICIES, SERVO_TEACHERS
from gatevision.weights import detector_for, resolve_model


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


def _add_common(p: argparse.ArgumentParser, base=None, image_size_help: str = "camera image size when images are needed") -> None:
    p.add_argument("--features", default=base and base.features, help=f"feature configuration: {', '.join(FEATURES)}")
    p.add_argument("--detector", default=base and base.detector, help="detector file (.onnx or .pt) for "
                   "detector-based features (default: the shipped weights/detector.onnx)")
    p.add_argument("--start", choices=START_CHOICES, default=base and base.start, help="start preset")
    p.add_argument("--image-size", type=int, default=base and base.image_size, help=image_size_help)
    p.add_argument("--camera", choices=("square", "paper"), default=base and base.camera,
                   help="square: a square 62-deg view (default); paper: the paper's 16:9 sensor squeezed into the "
                        "square image (93.8 deg horizontal); the detector must have been trained on the same camera")


PPO_FLAGS = (("steps", "total_steps"), ("envs", "n_envs"), ("lstm", "lstm_hidden"), ("n_steps", "n_steps"),
             ("minibatches", "n_minibatches"), ("epochs", "n_epochs"), ("lr", "learning_rate"),
             ("ent_coef", "ent_coef"), ("gamma", "gamma"), ("max_minutes", "max_minutes"),
             ("eval_every", "eval_every"), ("eval_episodes", "eval_episodes"))
"""``gatevision-nav train`` flags of PPOConfig fields (flag dest, field)."""


def load_train_config(path: str, argv=()):
    """A saved controller config: a run's ``nav_config.json``, a controller ``.zip`` (its
    embedded config) or a bare config file; its relative paths (detector, init_from) are
    found from here, or else from the file's folder or one above it (``cliconf.resolve_relative``;
    those not replaced by a flag in ``argv``)."""
    from gatevision.nav.train import NavTrainConfig

    if str(path).endswith(".zip"):
        from gatevision.nav.sb3 import read_meta

        data = read_meta(path)["config"]
    else:
        data = cliconf.read_config_file(path)
    return NavTrainConfig.from_dict(cliconf.resolve_relative_keys(data, path, {"detector": "file", "init_from": "file"}, argv))


def train_parser(base=None) -> argparse.ArgumentParser:
    """The training flags; ``base`` (a ``--config`` file's config) supplies their defaults,
    and a ``--preset`` given with it replaces its PPO settings."""
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig

    p = argparse.ArgumentParser(prog="gatevision-nav train", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="Train a RecurrentPPO (LSTM) controller with the chosen visual features.")
    p.add_argument("--config", default=None, metavar="FILE",
                   help=cliconf.CONFIG_HELP + " (a run's nav_config.json or a controller .zip)")
    _add_common(p, base)
    d = base or NavTrainConfig()
    p.add_argument("--out", default=None, help="run folder (default runs/nav-<features>)")
    p.add_argument("--preset", choices=sorted(PPO_PRESETS), default=None if base else "paper",
                   help="paper: Table 3; cpu: tuned for 2 cores (30 min); tiny: smoke tests")
    p.add_argument("--reward", choices=FORMS, default=d.reward_form, help="training reward form (Eq. 28-32)")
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
    from gatevision.features.adapter import BoxNoise

    noise = {BoxNoise(): "none", BoxNoise.measured(): "measured"}.get(d.box_noise)
    p.add_argument("--box-noise", choices=("none", "measured"), default=noise,
                   help="detector-error model on the oracle box (oracle-bb only)")
    p.add_argument("--episode-steps", type=int, default=d.episode_steps, help="L_episode in physics steps")
    p.add_argument("--critic", choices=("shared", "privileged"), default=d.critic,
                   help="privileged: asymmetric actor-critic, the critic reads the oracle box and the vehicle's "
                        "gate-frame state, the actor only its configuration's input")
    p.add_argument("--init-from", default=d.init_from, type=lambda t: None if t.lower() in ("none", "null") else t,
                   help="controller .zip whose matching parameters start the model (e.g. a distilled student)")
    p.add_argument("--randomize", nargs="+", default=None, metavar="CONDITION",
                   help="domain randomization: each episode draws one of these robustness-suite conditions (or "
                        "none): current, current-varying, thruster-gain, latency, actuator-noise, imu, frame-drop, "
                        "murky, low-light, far-gate, obstacle, hard-start (a start mix)")
    p.add_argument("--protocol", choices=("seeded", "paper"), default=d.protocol,
                   help="model selection: seeded = --eval-episodes seeded episodes, best success rate; paper = "
                        "Sec. 4.2: 200 test decisions in each of 12 envs, best summed reward R_bar (Eq. 25), and "
                        "the best model run 5 times with forced resets at the end (final_paper.json)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--overwrite", action="store_true", help="start again in a folder holding a run")
    p.add_argument("--no-progress", action="store_true")
    covered = ("env.reward_form", "env.start", "env.image_size", "env.episode_steps", "env.camera",
               "env.oracle", "env.privileged",  # set from the features and the critic (env_config)
               *(f"ppo.{field}" for _, field in PPO_FLAGS))
    cliconf.add_config_flags(p, NavTrainConfig, d, skip=covered, title="NavTrainConfig fields")
    return p


def config_from_args(args, base=None, given: set[str] | None = None):
    """``base`` (default: ``NavTrainConfig()``, the paper's) with the flags in ``given``
    (default: every hand-written flag not None) and the generated field flags applied."""
    from gatevision.features.adapter import BoxNoise
    from gatevision.nav.robust import randomization
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig

    if given is None:
        given = {k for k, v in vars(args).items() if v is not None}
    cfg = base or NavTrainConfig()
    ppo = PPO_PRESETS[args.preset] if "preset" in given and args.preset is not None else cfg.ppo
    ppo = replace(ppo, **{field: getattr(args, flag) for flag, field in PPO_FLAGS
                          if flag in given and getattr(args, flag) is not None})
    top = {k: getattr(args, k) for k in ("features", "detector", "critic", "init_from", "protocol", "seed")
           if k in given and (getattr(args, k) is not None or k in ("detector", "init_from"))}
    if top.get("features") is None:
        top.pop("features", None)
    if "features" in top:
        get_feature(top["features"])
    if "box_noise" in given and args.box_noise is not None:
        top["box_noise"] = BoxNoise.measured() if args.box_noise == "measured" else BoxNoise()
    env = {field: getattr(args, flag) for flag, field in (("reward", "reward_form"), ("start", "start"),
                                                         ("image_size", "image_size"),
                                                         ("episode_steps", "episode_steps"), ("camera", "camera"))
           if flag in given and getattr(args, flag) is not None}
    if "randomize" in given and args.randomize is not None:
        env["randomize"] = randomization(args.randomize)
    cfg = replace(cfg, **top, ppo=ppo, env=replace(cfg.env, **env))
    return cliconf.apply_config_flags(cfg, args)


def parse_train(argv: list[str]):
    """(NavTrainConfig, parsed flags) of a ``gatevision-nav train`` command line."""
    path = cliconf.config_path(argv)
    base = load_train_config(path, argv) if path else None
    parser = train_parser(base)
    args = parser.parse_args(argv)
    cfg = config_from_args(args, base, cliconf.given_dests(parser, argv))
    return replace(cfg, detector=detector_for(cfg.features, cfg.detector), init_from=resolve_model(cfg.init_from)), args


def _train(argv) -> int:
    from gatevision.nav.train import train_controller

    cfg, args = parse_train(argv)
    out = args.out or f"runs/nav-{cfg.features}"
    summary = train_controller(cfg, out, resume=args.resume, overwrite=args.overwrite, progress=not args.no_progress)
    print(json.dumps(summary, indent=2, default=float))
    return 0


def eval_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gatevision-nav eval", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="Evaluate a trained controller (--model) or the visual-servo baseline "
                                            "(--policy servo) on seeded episodes: q_S, q_E, q_M, q_C, rewards, SPL.")
    _add_common(p, image_size_help="camera image size (default: a controller trained on images keeps its own; the "
                                   "servo, or a controller trained on the oracle box read through --features bbox, "
                                   "renders at the detector's input size, as the pipeline's evaluation rows do)")
    p.add_argument("--model", default=None, help="controller .zip (it carries its own features configuration) or a "
                   "shipped name: bbox, basic-bb, teacher")
    p.add_argument("--pilot", default=None, help="an exported pilot .onnx (gatevision-nav export) instead of --model")
    p.add_argument("--policy", choices=("model", *SERVO_POLICIES), default="model",
                   help="model (--model or --pilot), servo (the visual-servo baseline: spins while searching) or "
                        "servo-sweep (the servo, driving forward along the likeliest bearing after each full turn), "
                        "servo-star (the servo, driving out-and-back legs from its start after a blind turn: turbid water)")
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
                   help="--suite: controllers to compare: 'servo', 'servo-sweep', 'servo-star', 'servo-escape', shipped names (bbox, "
                        "basic-bb, teacher), controller .zip files or pilot .onnx files (default: servo and the shipped "
                        "students); a learned one with reflexes on top: NAME+escape, NAME+star, NAME+escape+star")
    p.add_argument("--conditions", nargs="+", default=None, help="--suite: a subset of the conditions (default: all)")
    p.add_argument("--protocol", choices=("seeded", "paper"), default="seeded",
                   help="seeded: --episodes seeded episodes; paper: the paper's final evaluation (Sec. 4.2), 5 runs "
                        "of 200 decisions in each of 12 envs from forced resets, R_bar (Eq. 25) with its spread")
    p.add_argument("--success-region", choices=("strict", "paper"), default="strict",
                   help="strict: the opening shrunk by 0.10 m; paper: the Unity project's 4.0 x 2.5 m target")
    p.add_argument("--servo-threshold", default=None, metavar="T|detector",
                   help="the servo's box confidence threshold (--policy servo/servo-sweep, the suite's servos): a "
                        "number in (0, 1), or 'detector' for the detector file's saved operating threshold "
                        "(default: the servo's 0.5)")
    p.add_argument("--escape", action="store_true",
                   help="--model / --pilot with the escape reflex on top: pinned against something it cannot see (the "
                        "detector's box still while it drives), back off, step aside, drive past (the suite's name "
                        "for it: <controller>+escape; the servo's own: --policy servo-escape)")
    p.add_argument("--star", action="store_true",
                   help="--model / --pilot with the star search on top: after a full turn without a confident box, "
                        "legs out and back at the gate's depth until one shows (turbid water; the suite's name: "
                        "<controller>+star; the servo's own: --policy servo-star)")
    p.add_argument("--star-cue", type=float, default=None, metavar="CONF",
                   help="with --star: the lowest peak box confidence of a blind turn whose heading the first leg "
                        "follows (StarConfig.cue_confidence, default 0.1; in [0, 1))")
    return p


def request_from_args(args):
    """The ``EvalRequest`` of parsed ``gatevision-nav eval`` flags."""
    from dataclasses import fields

    from gatevision.nav.evalrun import DEFAULT_EPISODES, DEFAULT_SEED, EvalRequest

    kw = {f.name: getattr(args, f.name) for f in fields(EvalRequest) if hasattr(args, f.name)}
    kw["episodes"] = DEFAULT_EPISODES if args.episodes is None else args.episodes
    kw["seed"] = DEFAULT_SEED if args.seed is None else args.seed
    return EvalRequest(**kw)


def _eval(argv) -> int:
    args = eval_parser().parse_args(argv)
    if args.suite:
        from gatevision.nav.robust import run_suite

        from gatevision.nav.evalrun import suite_controllers

        if args.escape or args.star:
            raise ValueError("--suite takes the reflexes per controller: name it <controller>+escape, +star or "
                             "+escape+star in --controllers (e.g. bbox+escape), not --escape / --star")
        if args.star_cue is not None:
            raise ValueError("--star-cue is not available with --suite: its +star controllers run the default "
                             "StarConfig (their cells' key); use --model M --star --star-cue C on the starts, or "
                             "scripts/star_cue.py on a suite condition")
        controllers = suite_controllers(args.controllers, args.detector, args.image_size, args.servo_threshold,
                                        args.camera)
        result = run_suite(controllers, args.out or "runs/robust", conditions=args.conditions,
                           episodes=args.episodes or 30, seed=300_000 if args.seed is None else args.seed,
                           n_envs=args.envs, progress=True)
        print(result["table"])
        print(f"report: {result['report']}")
        return 0
    from gatevision.nav.evalrun import run_eval

    summary = run_eval(request_from_args(args))
    print(format_table([summary]))
    print(json.dumps(summary["files"], indent=2))
    return 0


def experiment_parser(base=None) -> argparse.ArgumentParser:
    """The experiment flags; ``base`` (a saved ``experiment.json``) supplies their defaults."""
    from gatevision.nav.distill import LOSS_WEIGHTINGS
    from gatevision.nav.experiments import CPU_FEATURES, ExperimentConfig

    d = base or ExperimentConfig()
    p = argparse.ArgumentParser(prog="gatevision-nav experiment", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="Exp. 1 (rewards: the four reward forms) or Exp. 2 (features: Table 6 "
                                            "configurations) over several seeds: one table (mean and spread) and plots. "
                                            "Every (configuration, seed) run has its own folder and resumes; rerun the "
                                            "same command to finish a killed grid, or --table-only to rebuild the table.")
    p.add_argument("which", choices=("rewards", "features"), nargs="?" if base else None,
                   default=base.which if base else None)
    p.add_argument("--config", default=None, metavar="FILE", help=cliconf.CONFIG_HELP + " (an experiment.json)")
    p.add_argument("--method", choices=("ppo", "distill"), default=d.method,
                   help="ppo: RecurrentPPO per run; distill: DAgger students of one shared --teacher (features only)")
    p.add_argument("--teacher", default=d.teacher, help="teacher of --method distill: a controller .zip, 'servo' (on the oracle box), "
                        "'servo-detector' (on the real detector's box) or 'servo-gated' (on the oracle box while the detector shows the gate)")
    p.add_argument("--rounds", type=int, default=d.rounds, help="DAgger rounds per run (--method distill)")
    p.add_argument("--episodes-per-round", type=int, default=d.episodes_per_round,
                   help="DAgger episodes per round (--method distill)")
    p.add_argument("--episode-steps", type=int, default=d.episode_steps, help="L_episode in physics steps (--method distill)")
    p.add_argument("--loss-weighting", choices=LOSS_WEIGHTINGS, default=d.loss_weighting,
                   help="--method distill: every 32-decision chunk (chunk) or every recorded episode (episode) "
                        "weighs the same in the imitation loss")
    p.add_argument("--epochs", type=int, default=d.epochs,
                   help="--method distill: passes over the aggregate per round (None: distill's default)")
    p.add_argument("--train-episodes", type=int, default=d.train_episodes,
                   help="--method distill: recorded episodes drawn per training pass (None: all of them)")
    p.add_argument("--teacher-search", choices=SEARCHES, default=d.teacher_search,
                   help="--method distill: how a servo teacher searches: spin on the spot, sweep (drive on "
                        "along the best cue's heading after each full turn) or star (out-and-back legs after a "
                        "blind turn)")
    p.add_argument("--start", choices=START_CHOICES, default=d.start,
                   help="start preset of every run's training and evaluation")
    p.add_argument("--stop-success", type=float, default=d.stop_success,
                   help="--method distill: stop a run's DAgger loop once a round's student passes this share alone")
    p.add_argument("--tbptt", type=int, default=d.tbptt,
                   help="--method distill: decisions per truncated-BPTT chunk (None: distill's default)")
    p.add_argument("--randomize", nargs="*", default=list(d.randomize), metavar="CONDITION",
                   help="--method distill: robustness conditions mixed into the training episodes (e.g. hard-start)")
    p.add_argument("--lr", type=float, default=d.learning_rate,
                   help="--method distill: Adam learning rate of every run (None: distill's default, 1e-3)")
    p.add_argument("--cnn-norm", action=argparse.BooleanOptionalAction, default=d.cnn_norm,
                   help="conv configurations: LayerNorm + tanh on the CNN's features (off: the paper's)")
    p.add_argument("--cnn-pool", type=int, default=d.cnn_pool,
                   help="conv configurations: the CNN average-pools the image by this factor (1: the paper's full "
                        "image; 2: half resolution, ~6x cheaper on a CPU)")
    configs = list(d.configs) if base else None
    p.add_argument("--features", nargs="+", default=configs if base and base.which == "features" else list(CPU_FEATURES),
                   help="configurations for 'features'")
    p.add_argument("--rewards", nargs="+", default=configs if base and base.which == "rewards" else list(FORMS),
                   choices=FORMS, help="forms for 'rewards'")
    p.add_argument("--detector", default=d.detector, help="detector for detector-based features")
    p.add_argument("--seeds", type=int, default=d.seeds, help="training seeds per configuration")
    p.add_argument("--preset", default=d.preset, help="PPO preset of every run")
    p.add_argument("--steps", type=int, default=d.steps, help="environment steps per run")
    p.add_argument("--max-minutes", type=float, default=d.max_minutes, help="wall-time limit per run")
    p.add_argument("--episodes", type=int, default=d.episodes, help="evaluation episodes per run")
    p.add_argument("--eval-seed", type=int, default=d.eval_seed, help="first evaluation episode seed")
    p.add_argument("--image-size", type=int, default=d.image_size, help="camera size for image-based features")
    p.add_argument("--out", default=None, help="experiment folder (default runs/exp-<which>)")
    p.add_argument("--table-only", action="store_true",
                   help="only rebuild the table, plots and report from the run folders in --out")
    raykit.add_argument(p, "run every (configuration, seed) as a task")
    p.add_argument("--ray-retries", type=int, default=2, help="retries of a failed Ray task")
    p.add_argument("--cpus-per-run", type=int, default=None, help="CPUs Ray reserves per run (default: 1 for ppo, 2 "
                   "for distill)")
    p.add_argument("--no-progress", action="store_true")
    return p


def _experiment(argv) -> int:
    from gatevision.nav.experiments import ExperimentConfig, run_experiment, summarize

    path = cliconf.config_path(argv)
    base = cliconf.config_from_dict(ExperimentConfig, cliconf.read_config_file(path)) if path else None
    args = experiment_parser(base).parse_args(argv)
    out = args.out or f"runs/exp-{args.which}"
    if args.table_only:
        result = summarize(out)
    else:
        detector = detector_for("bbox" if args.which == "features" else None, args.detector)
        teacher = args.teacher if args.teacher in SERVO_TEACHERS else resolve_model(args.teacher)
        cfg = ExperimentConfig(which=args.which, method=args.method,
                               configs=tuple(args.rewards if args.which == "rewards" else args.features),
                               seeds=args.seeds, preset=args.preset, steps=args.steps, max_minutes=args.max_minutes,
                               episodes=args.episodes, eval_seed=args.eval_seed, detector=detector,
                               image_size=args.image_size, teacher=teacher, rounds=args.rounds,
                               episodes_per_round=args.episodes_per_round, episode_steps=args.episode_steps,
                               loss_weighting=args.loss_weighting, epochs=args.epochs,
                               train_episodes=args.train_episodes,
                               teacher_search=args.teacher_search, start=args.start,
                               stop_success=args.stop_success, tbptt=args.tbptt, randomize=tuple(args.randomize),
                               cnn_pool=args.cnn_pool, cnn_norm=args.cnn_norm, learning_rate=args.lr)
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

    args.model = resolve_model(args.model)
    if Path(args.out).resolve() == Path(args.model).resolve():
        raise ValueError(f"--out {args.out!r} is the controller itself; the export would overwrite it: name a .onnx path")
    info = export_pilot(args.model, args.out)
    info["parity"] = check_parity(args.model, args.out, seed=args.seed, detector=args.detector)
    print(json.dumps(info, indent=2))
    if info["parity"]["max_abs_diff"] > 1e-5:
        print(f"gatevision-nav: error: pilot differs from the model by {info['parity']['max_abs_diff']:.2e} (> 1e-5)",
              file=sys.stderr)
        return 1
    return 0


def distill_parser(base=None) -> argparse.ArgumentParser:
    """The distillation flags; their defaults are ``base``'s values (a ``--config`` file's, or
    ``DistillConfig()``)."""
    from gatevision.nav.distill import LOSS_WEIGHTINGS, DistillConfig

    d = base or DistillConfig()
    p = argparse.ArgumentParser(prog="gatevision-nav distill", formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                                description="DAgger: distill a privileged teacher (a controller .zip reading the oracle "
                                            "box, or 'servo') into a vision student for --features, on the student's "
                                            "own rollouts with the real detector in the loop. Writes student.zip, a "
                                            "normal controller for eval, train --init-from and export.")
    p.add_argument("--config", default=None, metavar="FILE", help=cliconf.CONFIG_HELP + " (a run's distill_config.json)")
    p.add_argument("--features", default=d.features, help=f"the student's configuration: {', '.join(FEATURES)}")
    p.add_argument("--teacher", default=d.teacher, help="controller .zip (e.g. an oracle-bb policy), 'servo' (the servo on the oracle "
                   "box), 'servo-detector' (the servo on the real detector's box: labels the student can infer) or "
                   "'servo-gated' (the oracle box, only while the real detector shows the gate)")
    p.add_argument("--detector", default=d.detector, help="detector .onnx the student reads (sets the camera size)")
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
    p.add_argument("--loss-weighting", choices=LOSS_WEIGHTINGS, default=d.loss_weighting,
                   help="chunk: every BPTT chunk is one equal step (long timeouts weigh most); episode: every "
                        "recorded episode weighs the same")
    p.add_argument("--lr", type=float, default=d.learning_rate, help="Adam learning rate")
    p.add_argument("--lstm", type=int, default=d.lstm_hidden, help="student LSTM size")
    p.add_argument("--envs", type=int, default=d.n_envs, help="envs rolled out side by side (subprocesses)")
    p.add_argument("--minutes", type=float, default=d.minutes, help="safety cap on wall time")
    p.add_argument("--start", choices=START_CHOICES, default=d.start, help="start preset of the rollouts")
    p.add_argument("--image-size", type=int, default=d.image_size,
                   help="camera size (None: the detector's input size)")
    p.add_argument("--camera", choices=("square", "paper"), default=d.camera,
                   help="the env's camera; the detector must have been trained on the same camera")
    p.add_argument("--validation-episodes", type=int, default=d.validation_episodes,
                   help="after each round, the student alone on this many seeded episodes; the best round is kept "
                        "as best_student.zip (0: off)")
    p.add_argument("--randomize", nargs="*", default=list(d.randomize), metavar="CONDITION",
                   help="domain randomization of the rollouts: each episode draws one of these robustness-suite "
                        "conditions (or none), e.g. current latency murky; 'detector-faults' (box students) shows "
                        "the student misses and false boxes in 1/(n+1) of the episodes while the teacher reads the "
                        "clean box")
    p.add_argument("--episode-steps", type=int, default=d.episode_steps, help="L_episode in physics steps")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--resume", action="store_true", help="continue the run in --out (finished rounds are kept)")
    p.add_argument("--overwrite", action="store_true", help="start again in a folder holding a run")
    p.add_argument("--no-progress", action="store_true")
    cliconf.add_config_flags(p, DistillConfig, d, title="DistillConfig fields",
                             skip=("learning_rate", "lstm_hidden", "n_envs"))  # --lr, --lstm, --envs
    return p


def parse_distill(argv: list[str]):
    """(DistillConfig, parsed flags) of a ``gatevision-nav distill`` command line."""
    from gatevision.nav.distill import DistillConfig

    path = cliconf.config_path(argv)
    base = DistillConfig()
    if path:
        data = cliconf.read_config_file(path)
        keys = {"detector": "file", "teacher": "file"}  # a servo teacher's name is no file: it stays
        base = cliconf.config_from_dict(DistillConfig, cliconf.resolve_relative_keys(data, path, keys, argv))
    args = distill_parser(base).parse_args(argv)
    detector = detector_for(args.features, args.detector)
    teacher = args.teacher if args.teacher in SERVO_TEACHERS else resolve_model(args.teacher)
    cfg = replace(base, features=args.features, teacher=teacher, detector=detector, rounds=args.rounds,
                  episodes_per_round=args.episodes_per_round, beta_first=args.beta_first, beta_last=args.beta_last,
                  beta_rounds=args.beta_rounds, epochs=args.epochs, batch_episodes=args.batch_episodes,
                  tbptt=args.tbptt, loss_weighting=args.loss_weighting, learning_rate=args.lr, lstm_hidden=args.lstm, n_envs=args.envs,
                  minutes=args.minutes, seed=args.seed, start=args.start, image_size=args.image_size,
                  episode_steps=args.episode_steps, camera=args.camera, randomize=tuple(args.randomize),
                  validation_episodes=args.validation_episodes)
    return cliconf.apply_config_flags(cfg, args), args


def _distill(argv) -> int:
    from gatevision.nav.distill import distill

    cfg, args = parse_distill(argv)
    summary = distill(cfg, args.out or f"runs/distill-{cfg.features}", resume=args.resume, overwrite=args.overwrite,
                      progress=not args.no_progress)
    print(json.dumps(summary, indent=2, default=float))
    return 0


COMMANDS = {"features": _features, "train": _train, "distill": _distill, "eval": _eval, "export": _export,
            "experiment": _experiment}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        if argv and argv[0] not in ("-h", "--help"):
            print(f"gatevision-nav: error: unknown command {argv[0]!r}; the commands are {', '.join(COMMANDS)}\n",
                  file=sys.stderr)
        print("usage: gatevision-nav {features,train,distill,eval,export,experiment} [--help]\n\n"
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
