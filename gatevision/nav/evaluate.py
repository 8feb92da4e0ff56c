"""Seeded evaluation of a controller (learned or the servo): the paper's metrics (Eq. 25-27)
plus SPL and time to the gate, per-episode records for the plots."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from gatevision.features.adapter import BoxNoise, ObservationAdapter
from gatevision.features.registry import FeatureSpec
from gatevision.nav.env import NavEnvConfig
from gatevision.nav.rollout import EnvPool, run_episodes, run_window
from gatevision.nav.servo import SERVO_POLICIES, ServoConfig, VisualServo, for_camera, servo_config
from gatevision.reflex import EscapeConfig, ReflexLayer, Reflexes


def model_policy(model, deterministic: bool = True):
    """Wrap an SB3 (recurrent) model as ``policy(obs, episode_start) -> actions``."""
    state = {"lstm": None}

    def act(obs: dict, episode_start: np.ndarray) -> np.ndarray:
        actions, state["lstm"] = model.predict(obs, state=state["lstm"], episode_start=episode_start,
                                               deterministic=deterministic)
        return actions

    return act


def servo_policy(n_envs: int, config: ServoConfig | None = None):
    """The visual-servo baseline on the ``bbox`` key (detector or oracle box); the IMU's yaw
    angle (``imu[8]``) goes with it where the observation has one (``search='sweep'``), and a
    ``cue`` key's box (the detector's raw box, for ``escape``) where it has one."""
    servos = [VisualServo(config) for _ in range(n_envs)]

    def act(obs: dict, episode_start: np.ndarray) -> np.ndarray:
        n = len(obs["bbox"])  # an evaluation may step fewer envs than built (episodes < envs)
        if n > len(servos):
            raise ValueError(f"the servo policy was built for {len(servos)} envs, got observations of {n}")
        out = np.zeros((n, 4), dtype=np.float32)
        imu, cue = obs.get("imu"), obs.get("cue")
        for i, servo in enumerate(servos[:n]):
            if episode_start[i]:
                servo.reset()
            out[i] = servo(obs["bbox"][i], float(obs["depth"][i, 0]), None if imu is None else float(imu[i, 8]),
                           None if cue is None else cue[i])
        return out

    return act


def reflex_policy(policy, n_envs: int, reflexes: Reflexes):
    """``policy`` (any ``act(obs, episode_start)`` that reads the detector's ``bbox`` key) with
    hand-written reflexes on top (``gatevision.reflex.ReflexLayer``): the escape (the box
    standing still while the policy drives forward, or a turn on the spot whose yaw angle does
    not move: back off, step aside, drive past) and the star search (a full turn without a
    confident box: legs out and back at the gate's depth). The policy is stepped on every
    decision (its memory sees every frame); only its actions are overridden. Hand-written
    safety layers, named ``<controller>+escape``, ``+star``, ``+escape+star`` in the suite."""
    layers = [ReflexLayer(reflexes) for _ in range(n_envs)]

    def act(obs: dict, episode_start: np.ndarray) -> np.ndarray:
        if "bbox" not in obs:
            raise ValueError("the reflexes read the detector's box: the controller's features have no 'bbox' "
                             f"(got {sorted(obs)})")
        actions = np.array(policy(obs, episode_start), dtype=np.float32, copy=True)
        if len(actions) > len(layers):
            raise ValueError(f"the reflexes were built for {len(layers)} envs, got {len(actions)} actions")
        imu, depth = obs.get("imu"), obs.get("depth")
        for i, layer in enumerate(layers[:len(actions)]):
            if episode_start[i]:
                layer.reset()
            actions[i] = layer.override(actions[i], obs["bbox"][i], None if depth is None else float(depth[i, 0]),
                                        None if imu is None else float(imu[i, 8]))
        return actions

    return act


def escape_policy(policy, n_envs: int, config: EscapeConfig | None = None):
    """``reflex_policy`` with the escape reflex alone (``<controller>+escape``)."""
    return reflex_policy(policy, n_envs, Reflexes(escape=config or EscapeConfig()))


@dataclass(frozen=True)
class EvalTarget:
    """What an evaluation runs a policy in: the features it reads (``spec``), the env
    (``env``: as the policy was trained in it, with the image size its features need, or
    None), and the detector file for detector-based features. Every evaluation function takes
    one, or a controller's ``NavTrainConfig`` (read through ``EvalTarget.of``)."""

    spec: FeatureSpec
    env: NavEnvConfig
    detector: str | None = None

    @classmethod
    def of(cls, cfg) -> "EvalTarget":
        """``cfg`` itself if it is an EvalTarget; from a NavTrainConfig: its features, its
        ``env_config()`` and its detector."""
        if isinstance(cfg, cls):
            return cfg
        if not hasattr(cfg, "env_config"):
            raise TypeError(f"expected an EvalTarget or a NavTrainConfig, got {type(cfg).__name__}")
        return cls(spec=cfg.spec, env=cfg.env_config(), detector=cfg.detector)


@dataclass(frozen=True)
class PolicySpec:
    """A controller by name, so another process (a Ray actor) can build it: a servo
    (``servo``, ``servo-sweep``: ``nav.servo.SERVO_POLICIES``), a
    controller ``.zip`` (``model``) or an exported ``.onnx`` pilot (``pilot``)."""

    kind: str = "servo"
    path: str | None = None
    servo_threshold: float | None = None
    """A servo's box threshold (None: ``ServoConfig``'s)."""
    camera: str = "square"
    """The env's camera (a servo reads its boxes in that camera's terms: ``nav.servo.for_camera``)."""

    def __post_init__(self) -> None:
        if self.kind not in (*SERVO_POLICIES, "model", "pilot"):
            raise ValueError(f"policy kind must be one of {(*SERVO_POLICIES, 'model', 'pilot')}, got {self.kind!r}")
        if self.kind not in SERVO_POLICIES and not self.path:
            raise ValueError(f"a {self.kind} policy needs a path")

    def build(self, n_envs: int):
        """A fresh ``policy(obs, episode_start)`` for ``n_envs`` envs (fresh recurrent state)."""
        if self.kind in SERVO_POLICIES:
            return servo_policy(n_envs, for_camera(servo_config(self.kind, self.servo_threshold)[0], self.camera))
        if self.kind == "pilot":
            from gatevision.pilot import PilotPolicy

            return PilotPolicy(self.path).step
        from gatevision.nav.sb3 import load_controller

        model, _ = load_controller(self.path, device="cpu")
        return model_policy(model)


def summarize(episodes: list[dict], seconds: float) -> dict:
    """Eq. 25-27: mean reward (Eq. 25: the reward summed over an episode, averaged over the
    episodes), mean length, it/s, q_S, q_E, q_M and q_C, all over |T| = |S|+|E|+|M| (timeouts
    left out; q_C counts the episodes of T with a collision); plus, separately named: the
    Eq. 33 evaluation reward summed per episode (``mean_eval_return``, Eq. 25 applied to
    Eq. 33) and per step (``mean_eval_reward_per_step``), the share of ALL episodes with a
    collision (``collision_share``), the success rate over all episodes, SPL and the mean time
    to the gate."""
    n = len(episodes)
    outcomes = [e["outcome"] for e in episodes]
    s, em, m = outcomes.count("success"), outcomes.count("emerged"), outcomes.count("missed")
    t = s + em + m
    decisions = sum(e["length"] for e in episodes)
    spl = [e["shortest"] / max(e["path_length"], e["shortest"]) if e["outcome"] == "success" else 0.0
           for e in episodes]
    ttg = [e["time_s"] for e in episodes if e["outcome"] == "success"]
    returns = np.array([e["return"] for e in episodes])
    return {
        "episodes": n, "mean_reward": float(returns.mean()), "std_reward": float(returns.std()),
        "mean_eval_return": float(np.mean([e["eval_reward_mean"] * e["length"] for e in episodes])),
        "mean_eval_reward_per_step": float(np.mean([e["eval_reward_mean"] for e in episodes])),
        "mean_length": float(np.mean([e["length"] for e in episodes])), "it_per_s": decisions / max(seconds, 1e-9),
        "q_S": s / t if t else 0.0, "q_E": em / t if t else 0.0, "q_M": m / t if t else 0.0,
        "q_C": sum(e["collisions"] > 0 and e["outcome"] != "timeout" for e in episodes) / t if t else 0.0,
        "collision_share": float(np.mean([e["collisions"] > 0 for e in episodes])),
        "success_rate": s / n, "timeouts": outcomes.count("timeout"), "spl": float(np.mean(spl)),
        "time_to_gate_s": float(np.mean(ttg)) if ttg else None,
    }


class _EvalRecorder:
    """Per-episode records for the metrics and the path plots."""

    def __init__(self, physics_dt: float) -> None:
        self.physics_dt = physics_dt
        self.current: dict[int, dict] = {}
        self.records: list[dict] = []

    def begin(self, slot: int, seed: int, obs: dict, info: dict) -> None:
        self.current[slot] = {"seed": seed, "return": 0.0, "eval_sum": 0.0, "length": 0, "collisions": 0,
                              "shortest": float(info["target_distance"]), "path": [info["gate_coords"].tolist()],
                              "velocity": [[0.0, 0.0, 0.0]]}

    def step(self, slot: int, obs: dict, reward: float, info: dict, done: bool) -> None:
        rec = self.current[slot]
        rec["return"] += reward
        rec["eval_sum"] += float(info["eval_reward"])
        rec["length"] += 1
        rec["collisions"] += int(info["collision"])
        rec["path"].append(info["gate_coords"].tolist())
        rec["velocity"].append(info["gate_velocity"].tolist())
        if done:
            rec.update(outcome=str(info["outcome"]), path_length=float(info["path_length"]),
                       time_s=int(info["step"]) * self.physics_dt, eval_reward_mean=rec["eval_sum"] / rec["length"],
                       quarter=str(info["quarter"]))
            self.records.append(self.current.pop(slot))


def evaluate_policy(policy, cfg, episodes: int = 100, seed: int = 0, n_envs: int = 2, start: str | None = None,
                    detector: str | None = None, subprocess: bool | None = None,
                    seeds: list[int] | None = None, env_overrides: dict | None = None,
                    detector_faults: BoxNoise | None = None) -> dict:
    """Run ``episodes`` seeded episodes (seeds seed, seed+1, ...; or exactly ``seeds``) of
    ``policy`` in ``cfg`` (an EvalTarget or a NavTrainConfig), ``n_envs`` envs side by
    side, the detector once per step on all their images. No detector-error noise. The envs
    go to subprocesses when they render images (``subprocess=None``); results are the same
    either way. A run is repeatable from its seeds and ``n_envs``, but an episode is not always
    the same in another batch: the policy's float sums differ at ~1e-7 between batch sizes, which
    the closed loop can grow into another outcome, and detector faults (and oracle box noise) are
    drawn from one stream for the whole run, seeded by its first seed (session 46;
    ``scripts/trace_episodes.py`` reruns a suite cell whole for that reason). ``env_overrides`` replaces fields of
    the env config (e.g. ``disturb``, ``water``: the robustness suite); ``detector_faults``
    adds misses and false boxes to the detector's box."""
    target = EvalTarget.of(cfg)
    if detector is not None:
        target = replace(target, detector=detector)
    if start is not None:
        target = replace(target, env=replace(target.env, start=start))
    if seeds is None:
        if episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {episodes}")
        seeds = list(range(seed, seed + episodes))
    episodes = len(seeds)
    env_cfg = target.env
    if env_overrides:
        env_cfg = replace(env_cfg, **env_overrides)
    if not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs (--envs) must be an integer >= 1, got {n_envs!r}")
    n_envs = min(n_envs, episodes)
    if subprocess is None:
        subprocess = env_cfg.image_size is not None
    recorder = _EvalRecorder(env_cfg.vehicle.physics_dt)
    t0 = time.perf_counter()
    with EnvPool(env_cfg, n_envs, subprocess=subprocess) as pool:
        adapter = ObservationAdapter(target.spec, pool.observation_space, target.detector, box_noise=BoxNoise(),
                                     seed=seeds[0], detector_faults=detector_faults, camera=env_cfg.camera)
        run_episodes(pool, list(seeds), lambda obs, starts: policy(adapter(obs), starts), recorder)
    seconds = time.perf_counter() - t0
    records = sorted(recorder.records, key=lambda r: r["seed"])
    return {"summary": summarize(records, seconds), "episodes": records}


PAPER_PROTOCOL = {"runs": 5, "envs": 12, "steps": 200}
"""The paper's evaluation (Sec. 4.2, Table 3): 200 test steps (decisions) in each of 12 envs;
the final evaluation runs the best model 5 times with forced resets."""


def evaluate_paper_protocol(make_policy, cfg, runs: int = 5, envs: int = 12, steps: int = 200, seed: int = 0,
                            env_overrides: dict | None = None, detector_faults: BoxNoise | None = None,
                            subprocess: bool | None = None) -> dict:
    """The paper's protocol: ``runs`` times, ``envs`` envs each run exactly ``steps`` decisions
    from a forced reset (a new episode whenever one ends; env i's k-th episode of run r has
    seed ``seed + 100000 r + 1000 i + k``). ``make_policy(n_envs)`` builds a fresh policy per
    run. R_bar (Eq. 25) = the reward summed over the window and the envs, divided by the
    number of envs, once with the training form (``R_bar``) and once with Eq. 33
    (``R_bar_eval``); mean and spread over the runs. The episode statistics (Eq. 27) are over
    the episodes that ended inside a window (those cut by its end are outside |T|)."""
    if min(runs, envs, steps) < 1:
        raise ValueError(f"runs, envs and steps must be >= 1, got {runs}, {envs}, {steps}")
    target = EvalTarget.of(cfg)
    env_cfg = target.env
    if env_overrides:
        env_cfg = replace(env_cfg, **env_overrides)
    if subprocess is None:
        subprocess = env_cfg.image_size is not None
    per_run, records = [], []
    t0 = time.perf_counter()
    with EnvPool(env_cfg, envs, subprocess=subprocess) as pool:
        adapter = ObservationAdapter(target.spec, pool.observation_space, target.detector, box_noise=BoxNoise(),
                                     seed=seed, detector_faults=detector_faults, camera=env_cfg.camera)
        for r in range(runs):
            recorder = _EvalRecorder(env_cfg.vehicle.physics_dt)
            policy = make_policy(envs)
            streams = [list(range(seed + 100_000 * r + 1_000 * i, seed + 100_000 * r + 1_000 * (i + 1)))
                       for i in range(envs)]
            totals = run_window(pool, streams, lambda obs, starts: policy(adapter(obs), starts), recorder, steps)
            eval_total = sum(e["eval_sum"] for e in recorder.records)
            per_run.append({"R_bar": float(totals.mean()), "R_bar_eval": eval_total / envs,
                            "episodes": len(recorder.records)})
            records.extend(dict(e, run=r) for e in recorder.records)
    seconds = time.perf_counter() - t0
    finished = [e for e in records if e["outcome"] != "cut"]
    summary = summarize(records, seconds)
    for key in ("R_bar", "R_bar_eval"):
        vals = np.array([p[key] for p in per_run])
        summary[key], summary[f"{key}_std"] = float(vals.mean()), float(vals.std())
    summary.update(protocol="paper", runs=runs, envs=envs, window_steps=steps, finished_episodes=len(finished),
                   cut_episodes=len(records) - len(finished), per_run=per_run)
    return {"summary": summary, "episodes": records}


class _EvalActor:
    """One Ray actor: its own envs, detector session and policy."""

    def __init__(self, spec: PolicySpec, target: EvalTarget, n_envs: int) -> None:
        self.spec, self.target, self.n_envs = spec, target, n_envs

    def run(self, seeds: list[int]) -> list[dict]:
        policy = self.spec.build(self.n_envs)
        return evaluate_policy(policy, self.target, seeds=seeds, n_envs=self.n_envs)["episodes"]


def evaluate_ray(spec: PolicySpec, cfg, episodes: int = 100, seed: int = 0, actors: int = 2, n_envs: int = 1,
                 address: str | None = "local", chunk: int = 5, progress: bool = False) -> dict:
    """:func:`evaluate_policy` with the episodes spread over ``actors`` Ray actors (each with
    ``n_envs`` envs, its own detector and policy), in chunks of ``chunk`` seeds. Same seeds,
    same per-episode records and the same summary as a local run (but ``it_per_s``)."""
    from gatevision import raykit

    if episodes < 1 or actors < 1 or chunk < 1:
        raise ValueError(f"episodes, actors and chunk must be >= 1, got {episodes}, {actors}, {chunk}")
    seeds = list(range(seed, seed + episodes))
    chunks = [seeds[i:i + chunk] for i in range(0, len(seeds), chunk)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=episodes, unit="ep", desc="eval (ray)", dynamic_ncols=True)
    t0 = time.perf_counter()
    with raykit.session(address) as ray:
        Actor = ray.remote(num_cpus=1, max_restarts=1, max_task_retries=2)(_EvalActor)
        target = EvalTarget.of(cfg)
        spec = replace(spec, camera=target.env.camera)  # a servo reads boxes in the env camera's terms
        pool = [Actor.remote(spec, target, n_envs) for _ in range(min(actors, len(chunks)))]
        futures = [pool[k % len(pool)].run.remote(c) for k, c in enumerate(chunks)]
        results, errors = raykit.wait_all(ray, futures, bar, {f: len(c) for f, c in zip(futures, chunks)})
    if bar:
        bar.close()
    if errors:
        raise raykit.RayTasksFailed(f"{len(errors)} of {len(chunks)} evaluation chunks failed: {errors[0][1]}")
    records = sorted((r for part in results for r in part), key=lambda r: r["seed"])
    return {"summary": summarize(records, time.perf_counter() - t0), "episodes": records}


def format_table(rows: list[dict]) -> str:
    cols = [("name", "{}"), ("success_rate", "{:.2f}"), ("q_S", "{:.2f}"), ("q_E", "{:.2f}"), ("q_M", "{:.2f}"),
            ("q_C", "{:.2f}"), ("spl", "{:.2f}"), ("mean_reward", "{:.2f}"), ("mean_eval_return", "{:.1f}"),
            ("mean_length", "{:.0f}"), ("it_per_s", "{:.0f}")]
    head = " | ".join(c for c, _ in cols)
    lines = [f"| {head} |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(fmt.format(r[c]) if r.get(c) is not None else "-" for c, fmt in cols) + " |")
    return "\n".join(lines)
