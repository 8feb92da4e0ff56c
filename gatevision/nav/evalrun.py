"""One evaluation run, as ``gatevision-nav eval`` does it: resolve what is evaluated (a
controller ``.zip``, an exported pilot ``.onnx`` or the visual servo) into a policy and the
config of the env it runs in, run the seeded episodes (locally, on Ray, or under the paper's
protocol), and write the metrics JSON, the paths and outcome plots (and a video) into a
folder. The CLI only turns flags into an ``EvalRequest``."""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

from gatevision.features.registry import get_feature
from gatevision.nav.env import NavEnvConfig
from gatevision.nav.robust import file_digest
from gatevision.nav.servo import SERVO_POLICIES, for_camera, servo_config, servo_label
from gatevision.reflex import ESCAPE_SUFFIX, STAR_SUFFIX, make_reflexes, split_reflexes  # noqa: F401 (re-exported)
from gatevision.weights import detector_for, resolve_model

DEFAULT_EPISODES = 100
"""Seeded episodes of an evaluation unless told otherwise."""
DEFAULT_SEED = 1000
"""First episode seed of an evaluation unless told otherwise (disjoint from model
selection's SELECTION_SEED range and the main job's EVAL_SEED range)."""


def _reflex_flags(req) -> str:
    """The reflex flags a request sets, as typed (``--escape --star``)."""
    return " ".join(f for f, on in (("--escape", req.escape), ("--star", req.star)) if on)


def request_reflexes(req):
    """The reflexes ``req`` switches on, with its star cue (``EvalRequest.star_cue``) applied."""
    reflexes = make_reflexes(req.escape, req.star)
    if req.star_cue is None:
        return reflexes
    if req.policy != "model":
        raise ValueError(f"--star-cue is for --model / --pilot with --star, not --policy {req.policy} (the servo's "
                         f"own search keeps ServoConfig's cue)")
    if not req.star:
        raise ValueError(f"--star-cue {req.star_cue} sets the star search's cue: add --star")
    return replace(reflexes, star=replace(reflexes.star, cue_confidence=float(req.star_cue)))


def _check_reflex(what: str, cfg) -> None:
    """The reflexes read the detector's box: refuse them for features without one."""
    if not cfg.spec.reads_box:
        raise ValueError(f"{what}: the reflexes read the detector's box, and {cfg.features!r} has none")


@dataclass(frozen=True)
class EvalRequest:
    """What to evaluate and how (the fields of ``gatevision-nav eval``'s flags)."""

    model: str | None = None
    """Controller .zip (it carries its own features configuration) or a shipped name."""
    pilot: str | None = None
    """An exported pilot .onnx instead of ``model``."""
    policy: str = "model"
    """'model' (``model`` or ``pilot``), 'servo' (the visual-servo baseline), 'servo-sweep'
    (the servo with a search that moves between turns) or 'servo-star' (out-and-back legs from
    the start after a blind turn): ``nav.servo.SERVO_POLICIES``."""
    features: str | None = None
    """Evaluate with another features configuration of the same inputs (e.g. a controller
    trained on ``oracle-bb`` reading the real detector's ``bbox``); the servo's box source."""
    detector: str | None = None
    """Detector file for detector-based features (None: the controller's own, or the shipped one)."""
    start: str | None = None
    image_size: int | None = None
    camera: str | None = None
    """Env overrides (None: the controller's own); a camera other than the one it was trained
    with is refused. Without ``image_size``, a run that reads the detector but has no camera size of
    its own (the servo, or a controller trained on the oracle box evaluated with ``features``
    'bbox') renders at the detector's input size, as the pipeline's evaluation rows and the suite
    do (before session 53 it rendered at NavEnvConfig's 416 here: other episodes than the
    pipeline's rows of the same seeds)."""
    episodes: int = DEFAULT_EPISODES
    seed: int = DEFAULT_SEED
    envs: int = 2
    """Envs stepped side by side (one detector call per step)."""
    protocol: str = "seeded"
    """'seeded' (``episodes`` seeded episodes) or 'paper' (Sec. 4.2's final evaluation)."""
    success_region: str = "strict"
    """'strict' (the opening shrunk by 0.10 m) or 'paper' (the Unity 4.0 x 2.5 m target)."""
    ray: str | None = None
    """Ray address (None: local)."""
    ray_actors: int = 2
    name: str | None = None
    """Label in tables and plots."""
    out: str | None = None
    """Folder for the metrics and plots (None: beside the model)."""
    video: str | None = None
    """Also write the first episode's top view here (.gif/.mp4)."""
    progress: bool = True
    servo_threshold: str | None = None
    """--policy servo / servo-sweep: the box confidence the servo acts on (None: its 0.5;
    'detector': the detector file's saved operating threshold; or a number in (0, 1))."""
    escape: bool = False
    """A learned controller or pilot with the escape reflex on top (``nav.evaluate.reflex_policy``;
    its default name gets ``+escape``); the servo's own is ``--policy servo-escape``."""
    star: bool = False
    """A learned controller or pilot with the star search on top (its default name gets ``+star``);
    the servo's own is ``--policy servo-star``."""
    star_cue: float | None = None
    """With ``star``: the lowest peak confidence of a blind turn that the first leg follows
    (``StarConfig.cue_confidence``; None: its default). The default name gets ``-cue<C>``."""


@dataclass(frozen=True)
class Resolved:
    """What an ``EvalRequest`` names: the env config it runs in, a ``make_policy(n_envs)``
    (fresh recurrent state per call), the controller file and the pilot, if any."""

    cfg: object
    make_policy: object
    model_path: str | None
    pilot: object
    servo_threshold: float | None = None
    """The servo's threshold where it is not ServoConfig's default, else None."""


def resolve(req: EvalRequest) -> Resolved:
    """The controller and env config of ``req``: the model's own config (or the pilot's, or the
    servo's), with ``features``, ``detector`` (given, else the shipped one where the features or
    the servo need one) and the env overrides applied; a camera mismatch is refused."""
    from gatevision.nav.evaluate import model_policy, reflex_policy, servo_policy
    from gatevision.nav.train import NavTrainConfig

    model_path = resolve_model(req.model)
    detector = req.detector

    if req.policy not in ("model", *SERVO_POLICIES):
        raise ValueError(f"policy must be one of {('model', *SERVO_POLICIES)}, got {req.policy!r}")
    if req.servo_threshold is not None and req.policy not in SERVO_POLICIES:
        raise ValueError(f"--servo-threshold is for --policy {' / '.join(SERVO_POLICIES)}, not {req.policy!r}")
    reflexes = request_reflexes(req)
    flags = _reflex_flags(req)
    if reflexes.suffix and req.policy != "model":
        own = " / ".join(f"--policy servo-{f[2:]}" for f in flags.split())
        raise ValueError(f"{flags} puts reflexes on a learned controller or pilot; the servo has its own: "
                         f"{own}, not --policy {req.policy} {flags}")
    if req.policy in SERVO_POLICIES or req.features:
        detector = detector_for(req.features or "oracle-bb", detector)
    pilot = None
    trained_on_images = False  # a controller trained on camera images keeps its own image size
    if req.pilot:
        from gatevision.pilot import PilotPolicy

        pilot = PilotPolicy(req.pilot)
        cfg = NavTrainConfig.from_dict(pilot.config)
        trained_on_images = cfg.spec.needs_image
    elif req.policy == "model":
        from gatevision.nav.sb3 import load_controller

        if not model_path:
            raise ValueError("--model is required with --policy model")
        model, cfg = load_controller(model_path, device="cpu")
        trained_on_images = cfg.spec.needs_image
        if req.features:
            trained, wanted = cfg.spec, get_feature(req.features)
            if trained.dp_fc != wanted.dp_fc or trained.vision_fc != wanted.vision_fc or (
                    trained.reads_pixels != wanted.reads_pixels):
                raise ValueError(f"the model was trained on {cfg.features!r}, whose inputs differ from {req.features!r}")
            cfg = replace(cfg, features=req.features)
    else:
        cfg = NavTrainConfig(features=req.features or "oracle-bb", detector=detector)
    if pilot is not None or req.policy == "model":
        _check_camera(req.pilot or model_path, cfg, req.camera)
    if detector is not None:  # the one given, or the shipped one for --features / the servo
        cfg = replace(cfg, detector=detector)
    image_size = req.image_size
    if image_size is None and cfg.spec.needs_detector and not trained_on_images and cfg.detector is not None:
        from gatevision.tinyyolo.runtime import detector_input_size

        image_size = detector_input_size(cfg.detector)  # as the pipeline's rows and the suite's servos render
    cfg = cfg.with_env(**{k: v for k, v in (("start", req.start), ("image_size", image_size),
                                            ("camera", req.camera)) if v is not None})
    if pilot is not None:
        def make_policy(n):
            pilot.state = None
            return reflex_policy(pilot.step, n, reflexes) if reflexes.suffix else pilot.step
    elif req.policy == "model":
        if reflexes.suffix:
            make_policy = lambda n: reflex_policy(model_policy(model), n, reflexes)  # noqa: E731
        else:
            make_policy = lambda n: model_policy(model)  # noqa: E731  (fresh LSTM state per run)
    else:
        servo_cfg, threshold = servo_config(req.policy, req.servo_threshold, cfg.detector)
        servo_cfg = for_camera(servo_cfg, cfg.env.camera)
        make_policy = lambda n: servo_policy(n, servo_cfg)  # noqa: E731
        return Resolved(cfg=cfg, make_policy=make_policy, model_path=None, pilot=None, servo_threshold=threshold)
    if reflexes.suffix:
        _check_reflex(flags, cfg)
    return Resolved(cfg=cfg, make_policy=make_policy, model_path=model_path, pilot=pilot)


def run_eval(req: EvalRequest) -> dict:
    """Run ``req``; returns the summary (the metrics, plus ``files`` written)."""
    from gatevision.nav import plots
    from gatevision.nav.evaluate import PolicySpec, evaluate_policy, evaluate_ray

    r = resolve(req)
    cfg, make_policy, model_path, pilot = r.cfg, r.make_policy, r.model_path, r.pilot
    policy_label = servo_label(req.policy, r.servo_threshold)
    name = req.name or (f"pilot:{cfg.features}" if pilot else f"{policy_label}:{cfg.features}") + (
        request_reflexes(req).suffix + ("" if req.star_cue is None else f"-cue{req.star_cue:g}")
        if not req.name else "")
    overrides = {"success_region": req.success_region} if req.success_region != "strict" else None
    # the files' digests before the episodes (a file replaced during a long evaluation is not the one recorded);
    # the detector's only where the run reads one (scripts/ship_weights.py --mixed-controller checks both)
    digests = {"detector_digest": file_digest(cfg.detector) if cfg.spec.needs_detector else None, "model_digest": file_digest(req.pilot or model_path)}
    if req.protocol == "paper":
        if req.ray is not None:
            raise ValueError("--protocol paper runs its 12 envs in one process; leave out --ray")
        from gatevision.nav.evaluate import evaluate_paper_protocol

        result = evaluate_paper_protocol(make_policy, cfg, seed=req.seed, env_overrides=overrides)
        name += " (paper protocol)"
    elif req.ray is not None:
        if overrides:
            raise ValueError("--success-region paper is not available with --ray")
        if req.escape or req.star:
            raise ValueError(f"{_reflex_flags(req)} not available with --ray (run without --ray)")
        spec = PolicySpec("pilot", req.pilot) if pilot else PolicySpec(req.policy, model_path, r.servo_threshold)
        result = evaluate_ray(spec, cfg, episodes=req.episodes, seed=req.seed, actors=req.ray_actors,
                              n_envs=req.envs, address=req.ray, progress=req.progress)
    else:
        result = evaluate_policy(make_policy(req.envs), cfg, episodes=req.episodes, seed=req.seed,
                                 n_envs=req.envs, env_overrides=overrides)
    source = req.pilot or model_path
    out = Path(req.out or (Path(source).parent if source else f"runs/eval-{req.policy}-{cfg.features}"))
    out.mkdir(parents=True, exist_ok=True)
    tag = name.replace(":", "_").replace("/", "_").replace(" (paper protocol)", "_paper-protocol")
    if req.success_region != "strict":
        tag += "_paper-region"
    if req.start:  # a start other than the controller's own: runs of one controller on several starts
        tag += f"_{cfg.start}-start"  # into one folder keep apart (session 18 overwrote one with another)
    summary = {"name": name, "features": cfg.features, "start": cfg.start, "success_region": req.success_region,
               **({} if req.star_cue is None else {"star_cue": req.star_cue}), **result["summary"],
               **digests}
    (out / f"eval_{tag}.json").write_text(json.dumps({"summary": summary, "episodes": [
        {k: v for k, v in e.items() if k not in ("path", "velocity")} for e in result["episodes"]]}, indent=2) + "\n")
    plots.paths(result["episodes"], out / f"paths_{tag}.png", title=f"{name} ({cfg.start} start)")
    plots.outcome_bars({name: summary}, out / f"outcomes_{tag}.png")
    summary["files"] = {"json": str(out / f"eval_{tag}.json"), "paths": str(out / f"paths_{tag}.png")}
    if req.video:
        write_episode_video(cfg, make_policy(1), req.seed, req.video)
        summary["files"]["video"] = req.video
    return summary


def write_episode_video(cfg, policy, seed: int, path: str) -> None:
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


def _check_camera(name: str, cfg, camera: str | None) -> None:
    """A learned controller runs with the camera it was trained with: refuse another one."""
    if camera is not None and cfg.camera != camera:
        raise ValueError(f"camera mismatch: {name!r} was trained with the {cfg.camera!r} camera, not --camera {camera}")


def suite_controllers(names: list[str] | None, detector: str | None, image_size: int | None,
                      servo_threshold: str | None = None, camera: str | None = None) -> dict:
    """name -> (make_policy, NavTrainConfig[, source file]) for the robustness suite (a learned
    controller or pilot carries its file, so the suite's cells follow the file); every controller reads
    the real detector (the servo its box, acting on boxes above ``servo_threshold``: see
    ``nav.servo.servo_config``; a servo with another threshold than its 0.5 is named ``servo@T``).
    ``camera``: the servos' env camera (None: square); a learned controller keeps its own, and one
    trained with another camera than a given ``camera`` is refused."""
    from gatevision import weights
    from gatevision.nav.evaluate import model_policy, reflex_policy, servo_policy
    from gatevision.nav.sb3 import load_controller
    from gatevision.nav.train import NavTrainConfig

    if names is None:
        names = ["servo"] + [n for n in ("bbox", "basic-bb") if n in weights.available()]
    if servo_threshold is not None and not any(n in SERVO_POLICIES for n in names):
        raise ValueError(f"--servo-threshold sets the servo's threshold, but no servo is among --controllers {names}")
    out = {}
    for name in names:
        if name in SERVO_POLICIES:
            det = detector_for("bbox", detector)
            if det is None:
                raise ValueError("the servo needs a detector: pass --detector (no shipped detector found)")
            if image_size is None:
                from gatevision.tinyyolo.runtime import detector_input_size

                image_size = detector_input_size(det)
            servo_cfg, threshold = servo_config(name, servo_threshold, det)
            servo_cfg = for_camera(servo_cfg, camera)
            out[servo_label(name, threshold)] = (lambda n, c=servo_cfg: servo_policy(n, c),
                                                 NavTrainConfig(features="bbox", detector=det,
                                                                env=NavEnvConfig(image_size=image_size,
                                                                                 camera=camera or "square")))
            continue
        base, reflexes = split_reflexes(name)
        suffix = reflexes.suffix
        if suffix and base in SERVO_POLICIES:
            raise ValueError(f"{name!r}: the servo's reflexes are its own policies, --controllers servo-escape "
                             f"or servo-star")
        if not base:
            raise ValueError(f"{name!r}: name a controller before {suffix!r}, e.g. bbox{suffix}")
        if base.endswith(".onnx"):
            from gatevision.pilot import PilotPolicy

            pilot = PilotPolicy(base)
            cfg = NavTrainConfig.from_dict(pilot.config)
            _check_camera(name, cfg, camera)
            if suffix:
                _check_reflex(name, cfg)

            def make(n, p=pilot, r=reflexes):
                p.state = None
                return reflex_policy(p.step, n, r) if r.suffix else p.step

            out[f"pilot:{Path(base).stem}" + suffix] = (
                make, replace(cfg, detector=detector or cfg.detector), base)
        else:
            source = resolve_model(base)
            model, cfg = load_controller(source, device="cpu")
            _check_camera(name, cfg, camera)
            if not cfg.spec.needs_detector:
                raise ValueError(f"{name!r} reads {cfg.features!r}, not the detector: the suite evaluates deployable "
                                 f"controllers (the oracle box is not available on a robot)")
            if suffix:
                _check_reflex(name, cfg)
            label = (Path(base).stem if base.endswith(".zip") else base) + suffix
            make = ((lambda n, m=model, r=reflexes: reflex_policy(model_policy(m), n, r)) if suffix
                    else (lambda n, m=model: model_policy(m)))
            out[label] = (make, replace(cfg, detector=detector or cfg.detector), str(source))
    return out


