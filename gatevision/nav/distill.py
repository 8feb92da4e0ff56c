"""DAgger distillation of a privileged teacher into a vision student (Ross et al. 2011).

Each round rolls out a mixture of the current student and the teacher (at every decision
the teacher's action is executed with probability beta, which decays over the rounds from
``beta_first`` to ``beta_last``) and records, for every decision, what the student sees
(the camera frame at the detector's input size as JPEG, IMU, depth, episode start) and what
the teacher would do in that same state (the teacher reads its own privileged input: the
oracle box, or the ``servo`` on it). All rounds' data are aggregated and the student's
recurrent policy is regressed onto the teacher's actions by truncated back-propagation
through time over the recorded episodes.

The student is the network ``gatevision-nav train`` builds for the same features (Table-6
Vision-FC and DP layers, LSTM), saved as a normal controller ``.zip``.

Data on disk (``DIR/data/round_NNN.npz``, one file per round, written atomically): the
frames as JPEG bytes (quality 95 like the detector's training images) with offsets, and
float32 arrays ``imu`` (N, 9), ``depth`` (N, 1), ``oracle`` (N, 5), ``privileged`` (N, 9),
``teacher_action`` / ``executed_action`` (N, 4), ``episode_start`` (N,), ``episode`` (N,),
and per episode ``seeds``, ``lengths``, ``success`` and ``faulted`` (shown detector faults, see
:class:`FaultPlan`; absent in rounds written before it).
Detector taps are recomputed from the frames when training (one batched ONNX call per
minibatch), so memory stays at the size of the JPEGs; only box-only inputs are cached.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np
import torch

from gatevision.cliconf import same_path
from gatevision.features.adapter import FAULT_DRAWS, BoxNoise, ObservationAdapter
from gatevision.features.registry import get_feature
from gatevision.nav.env import GateNavEnv, NavEnvConfig, canonical_start
from gatevision.nav.rollout import EnvPool, run_episodes
from gatevision.nav.servo import GATE_MEMORY, SEARCHES, SERVO_TEACHERS, ServoConfig, for_camera, servo_threshold

ROUND_KEYS = ("imu", "depth", "oracle", "privileged", "teacher_action", "executed_action", "episode_start", "episode")
LOSS_WEIGHTINGS = ("chunk", "episode")
"""``DistillConfig.loss_weighting``. Why 'episode' exists (session 7, raw-bb seed 0 of the grid
at 987f805): the round-2 student, driving round 3 alone, passed 39/40 but dived to 7.8 m in a
few long episodes (95th depth percentile), whose teacher labels say 'up' for hundreds of
decisions; the round-3 student trained on that aggregate surfaced within 7-19 decisions in
all 40 round-4 episodes (the teacher said 'down', -0.5 to -1.0), 0/40. Measured closed loop
(session 8, bbox, seeds 0 and 1): 'episode' 0.88 / 0.70 against 'chunk' 0.62 / 0.78, and it
still collapsed; the cause was underfitting (see ``DistillConfig.epochs``). With 16 epochs
(session 36, docs/RESULTS.md "Sessions 35-36"): the ``basic-bb`` recipe's round-3 student,
trained on an aggregate where 3 circling timeouts carry 79% of the teacher-executed gap,
collapsed under 'chunk' at all 3 seeds (13, 8, 1 of 40); round 3 retrained with 'episode' 37/40.
The recipe cut to 7 rounds with 'episode' passes ``hard`` 0.93 +- 0.02 over 3 seeds in 20-30 min.
The default stays 'chunk': the recorded recipes and the main job's rows were measured with it."""

ROUND_SEED_STRIDE = 1_000_000
"""Episode seeds of round r are seed * ROUND_SEED_STRIDE + r * 10 000 + k: disjoint from the
evaluation ranges (1000.., 10 000.., 100 000..) for any seed >= 1, and from one another."""

FAULTS = "detector-faults"
"""The robustness condition a distillation randomizes on the student's input, not in the env."""
FAULT_STREAM = 0xFA17
"""Random stream (with the episode seed) of an episode's fault draws, apart from the env's."""


def env_randomize(names) -> tuple[str, ...]:
    """The ``randomize`` names that are env variants (all but :data:`FAULTS`)."""
    return tuple(n for n in names if n != FAULTS)


class FaultPlan:
    """Detector faults as domain randomization (``randomize`` holding 'detector-faults'): an
    episode shows the student the robustness suite's faults (misses and false boxes, at the
    ``detector-faults`` condition's rates) with probability 1 / (len(randomize) + 1), the share
    each env condition gets. Whether an episode is faulted, and its faults' uniform draws, are
    functions of the episode seed only, so the rollout (where the student drives on the faulty
    box) and the training (where its box is recomputed from the recorded frame) see the same
    faults without storing boxes; the teacher always reads the clean box."""

    def __init__(self, randomize) -> None:
        from gatevision.nav.robust import CONDITIONS

        names = tuple(dict.fromkeys(randomize))
        self.model = CONDITIONS[FAULTS].detector_faults if FAULTS in names else None
        self.share = 1.0 / (len(names) + 1) if self.model is not None else 0.0

    @property
    def active(self) -> bool:
        return self.model is not None

    def faulted(self, seed: int) -> bool:
        return self.active and bool(np.random.default_rng([int(seed), FAULT_STREAM]).random() < self.share)

    def draws(self, seed: int, n: int) -> np.ndarray:
        """The (n, FAULT_DRAWS) draws of an episode's first n frames (a prefix of any longer call's)."""
        return np.random.default_rng([int(seed), FAULT_STREAM, 1]).random((n, FAULT_DRAWS))

    def apply(self, boxes: np.ndarray, draws: np.ndarray) -> np.ndarray:
        return self.model.apply_faults(boxes, draws)


@dataclass(frozen=True)
class DistillConfig:
    """DAgger settings. Defaults: a CPU size (about 30 minutes for ``bbox`` on 2 cores)."""

    features: str = "basic-bb"
    """The student's feature configuration (Table 6)."""
    teacher: str = "servo"
    """A trained controller .zip (its own privileged inputs, e.g. ``oracle-bb``), 'servo' (the
    visual servo on the oracle box) or 'servo-detector' (the servo on the real detector's box:
    the box every detector-based student reads, so every label is a function of what the
    student saw) or 'servo-gated' (the servo on the oracle box, but only while the real detector
    shows the gate); see :data:`SERVO_TEACHERS`."""
    teacher_search: str = "spin"
    """How a servo teacher searches while it sees no gate (``ServoConfig.search``): 'spin' on
    the spot (the classical servo) or 'sweep' (after each full turn, drive along the heading of
    the best cue; the ``servo-sweep`` baseline, 0.92 vs 0.82 on the hard start with the main
    detector, docs/RESULTS.md) or 'star' (after a blind turn, out-and-back legs from where it ended: the
    ``servo-star`` baseline, for turbid water). Only for the servo teachers."""
    teacher_escape: bool = False
    """A servo teacher that steps around what blocks its approach (``ServoConfig.escape``: a box
    that stops moving while it drives means it is blocked; the ``servo-escape`` baseline). Only
    for the servo teachers. The teacher's stall rule reads its own forward command, not the
    executed (mixed) action: where a student hovers in front of a gate the teacher would drive
    at, its labels can show an escape with no obstacle there. Measured (session 17, docs/RESULTS.md): its
    bbox student did not learn the escape; ``escape_policy`` puts it on top instead."""
    teacher_threshold: str | None = None
    """A servo teacher's box confidence threshold (``nav.servo.servo_threshold``): None, the
    servo's 0.5; 'detector', the operating threshold saved in ``detector`` (for a detector whose
    confidences sit below 0.5, e.g. one trained on many negatives); or a number in (0, 1)."""
    detector: str | None = None
    """The detector the student reads (.onnx); its input size sets the camera size."""
    rounds: int = 6
    """DAgger rounds (rollouts + training on the aggregate). With 4 epochs per round the bbox
    student needed 12 (88% after 8, 100% after 12; 100 seeded episodes, docs/RESULTS.md); with 16 every
    student-driven round of two seeds passed 40/40, so 6 suffice (docs/RESULTS.md, session 8)."""
    episodes_per_round: int = 40
    """Episodes rolled out per round."""
    beta_first: float = 1.0
    """Teacher-mixing probability of the first round (1: the teacher drives)."""
    beta_last: float = 0.0
    """Teacher-mixing probability once the decay is over (0: the student drives)."""
    beta_rounds: int | None = 4
    """Rounds over which beta decays linearly from beta_first to beta_last (None: all of
    them); the rounds after it run at beta_last, on the student's own states (measured: the
    student's own-rollout success rose 13% -> 3% -> 45% -> 40% -> 73% over four such rounds)."""
    epochs: int = 16
    """Passes over the aggregated data after each round. Measured (bbox, servo teacher, 6 rounds,
    seeds 0 and 1, 100 seeded episodes; docs/RESULTS.md session 8): 4 epochs underfit (the round-3
    student's MSE on its own training round 0.065; a memoryless probe on the same inputs fits it
    at 0.017) and the students collapse once they drive (0.62 and 0.78 success); 16 epochs: no
    collapse (every student-driven round 40/40), 0.98 and 1.00."""
    train_episodes: int | None = None
    """Episodes per training pass (epoch): each epoch draws this many of the aggregate's
    recorded episodes, without replacement (seeded), so a round's training costs at most
    ``epochs x train_episodes`` episode passes however large the aggregate grows. None (the
    default): every recorded episode, every epoch. Late rounds are otherwise mostly training
    (11-round ``basic-bb`` recipe, seed 0, docs/RESULTS.md session 34: 335 s of training against
    84 s of rollouts in round 10); the policy carries over from round to round, so old rounds
    need not be fitted from scratch again. Measured (session 35, that recipe, seed 0, N = 100):
    34.5 instead of 52.3 min, but ``hard`` 0.85 instead of 0.91, hence off by default."""
    batch_episodes: int = 4
    """Episodes per minibatch (4 rather than 16: 4x the gradient steps for the same compute;
    measured: 88% vs 43% success, with the servo vs the PPO teacher, see docs/RESULTS.md)."""
    tbptt: int = 32
    """Decisions per truncated-BPTT chunk (the LSTM state is carried, the gradient cut)."""
    loss_weighting: str = "chunk"
    """'chunk': every BPTT chunk's masked mean error is one gradient step's loss, so a 400-
    decision timeout weighs 13 chunks against a 60-decision pass's 2; 'episode': each step's
    error is weighted by 1/(its episode's length), so every recorded episode weighs the same
    in an epoch and a round of long failing episodes cannot flood the aggregate (see
    ``LOSS_WEIGHTINGS``)."""
    learning_rate: float = 1e-3
    """Adam, a fresh optimizer each round."""
    lstm_hidden: int = 64
    """The student's LSTM size (the ``cpu`` PPO preset's)."""
    student_log_std: float = -1.0
    """Log-std of the student's action distribution after distillation (std 0.37): the
    exploration a later ``train --init-from`` starts with (distillation fits only the mean)."""
    n_envs: int = 2
    """Envs rolled out side by side (in subprocesses)."""
    minutes: float | None = None
    """Safety cap on wall time: no new round or epoch starts after it."""
    seed: int = 0
    start: str = "unity"
    """Start preset of the rollouts."""
    reward_form: str = "complex"
    image_size: int | None = None
    """Camera size; None: the detector's input size (no downscaling, cheapest render)."""
    camera: str = "square"
    """The env's camera (``NavEnvConfig.camera``); the detector must have been trained with it."""
    validation_episodes: int = 0
    """After each round, run the student alone (deterministic) on this many seeded episodes
    (seeds from VALIDATION_SEED, apart from every rollout seed) and keep the best round as
    ``best_student.zip`` (by success, then SPL): late DAgger rounds can be worse than earlier
    ones. 0: no extra episodes; the rounds after the beta decay (beta 0) still score the
    previous round's student for free (their rollouts are that student alone, deterministic,
    on fresh seeded episodes: ``student_rollout`` in rounds.json), and the best of those is
    kept as ``best_student.zip`` (the last round's student is scored only by validation or
    ``score_last``)."""
    score_last: bool = False
    """Score the last round's student too: after the last round's training, roll out round
    ``rounds``'s episodes (``round_seeds(rounds)``) with that student alone (beta 0,
    deterministic), the same free score every later round gives the round before, so the last
    student can be kept as ``best_student.zip``. Costs one round's rollouts. The rollouts are
    saved as ``data/round_NNN.npz``: a resume with more rounds trains on them without rolling
    them out again, and ends as a straight run of that length. Needs ``beta_last`` 0 and
    ``validation_episodes`` 0 (validation already scores every round)."""
    stop_success: float | None = None
    """Stop early once a student alone reaches this success rate on its scoring episodes (the
    free score of a beta-0 round's rollouts, or ``validation_episodes``): that student is kept
    as ``best_student.zip`` and no further round runs (the round whose rollouts scored it is
    not trained on; its data stays in ``data/`` for a resume with another threshold). None: all
    ``rounds`` run. Deterministic: the scores come from seeded, deterministic rollouts."""
    stop_min_own_rounds: int = 0
    """``stop_success`` applies only to a student that has trained on at least this many rounds of
    its own rollouts (beta 0); before that a student that passes the bar is still scored and may be
    kept as ``best_student.zip``, but the run goes on (and on the free score a tie goes to the
    student with its own rounds). 0 (the default): any student may stop it, ties keep the earlier.
    With the default beta decay the first beta-0 round's rollouts score a student trained only on
    teacher-mixed data; 1 makes the run train on one round of the student's own states first."""
    randomize: tuple[str, ...] = ()
    """Domain randomization of the rollouts: robustness-suite condition names
    (``nav.robust.RANDOMIZABLE``); each episode draws one of them or none. 'detector-faults'
    may be one of them (for students that read the detector's box): it acts on what the student
    reads, not on the env, so it is drawn apart (see :class:`FaultPlan`), and the teacher
    always reads the clean box: the labels say what to do as if the detector had not failed."""
    episode_steps: int = 4000
    """L_episode (physics steps)."""
    jpeg_quality: int = 95
    cnn_pool: int = 1
    """``NavTrainConfig.cnn_pool`` of a ``conv`` student: its CNN average-pools the image by
    this factor first (1: the paper's full image; 2: the CPU-sized 128 px of a 256 detector)."""
    cnn_norm: bool = False
    """``NavTrainConfig.cnn_norm`` of a ``conv`` student (LayerNorm + tanh on its CNN's features)."""

    def __post_init__(self) -> None:
        spec = get_feature(self.features)
        object.__setattr__(self, "start", canonical_start(self.start))
        NavEnvConfig(camera=self.camera, image_size=None)  # validates the camera's name
        from gatevision.nav.robust import randomization

        randomization(env_randomize(self.randomize))  # unknown names fail here
        if FAULTS in self.randomize and not spec.reads_box:
            raise ValueError(f"--randomize {FAULTS} acts on the detector's box, and a {self.features!r} student "
                             f"reads no box; pick a '-bb' or 'bbox' configuration or leave {FAULTS} out")
        if spec.is_oracle:
            raise ValueError("the student must read its own sensors: 'oracle-bb' is the teacher's configuration")
        if self.validation_episodes < 0:
            raise ValueError(f"DistillConfig.validation_episodes must be >= 0, got {self.validation_episodes}")
        for name in ("rounds", "episodes_per_round", "epochs", "batch_episodes", "tbptt", "lstm_hidden", "n_envs"):
            if getattr(self, name) < 1:
                raise ValueError(f"DistillConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.train_episodes is not None and (not isinstance(self.train_episodes, int) or self.train_episodes < 1):
            raise ValueError(f"DistillConfig.train_episodes must be an integer >= 1 (or None: all), got "
                             f"{self.train_episodes!r}")
        for name in ("beta_first", "beta_last"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"DistillConfig.{name} must be in [0, 1], got {getattr(self, name)}")
        if self.loss_weighting not in LOSS_WEIGHTINGS:
            raise ValueError(f"loss_weighting must be one of {LOSS_WEIGHTINGS}, got {self.loss_weighting!r}")
        if self.teacher not in SERVO_TEACHERS and not self.teacher.endswith(".zip"):
            raise ValueError(f"teacher must be a controller .zip or one of {', '.join(SERVO_TEACHERS)}, "
                             f"got {self.teacher!r}")
        if self.teacher_search not in SEARCHES:
            raise ValueError(f"teacher_search must be one of {SEARCHES}, got {self.teacher_search!r}")
        if self.teacher_search != "spin" and self.teacher not in SERVO_TEACHERS:
            raise ValueError(f"teacher_search={self.teacher_search!r} is for the servo teachers "
                             f"({', '.join(SERVO_TEACHERS)}), not the controller {self.teacher!r}")
        if self.teacher_escape and self.teacher not in SERVO_TEACHERS:
            raise ValueError(f"teacher_escape is for the servo teachers ({', '.join(SERVO_TEACHERS)}), "
                             f"not the controller {self.teacher!r}")
        if self.teacher_threshold is not None:
            if self.teacher not in SERVO_TEACHERS:
                raise ValueError(f"teacher_threshold is for the servo teachers ({', '.join(SERVO_TEACHERS)}), "
                                 f"not the controller {self.teacher!r}")
            if str(self.teacher_threshold).strip().lower() != "detector":
                servo_threshold(self.teacher_threshold)  # a number in (0, 1), else a clear error
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in 1..100, got {self.jpeg_quality}")
        if self.beta_rounds is not None and self.beta_rounds < 1:
            raise ValueError(f"beta_rounds must be >= 1 (or None), got {self.beta_rounds}")
        if self.minutes is not None and self.minutes <= 0:
            raise ValueError(f"minutes must be > 0, got {self.minutes}")
        if not isinstance(self.stop_min_own_rounds, int) or self.stop_min_own_rounds < 0:
            raise ValueError(f"DistillConfig.stop_min_own_rounds must be an integer >= 0, got {self.stop_min_own_rounds!r}")
        if self.score_last and (self.beta_last != 0.0 or self.validation_episodes):
            raise ValueError(f"DistillConfig.score_last scores the last student alone on the next round's rollouts: "
                             f"it needs beta_last 0 (got {self.beta_last}) and validation_episodes 0 (got "
                             f"{self.validation_episodes}; validation already scores every round)")
        if self.stop_success is not None and not 0.0 < self.stop_success <= 1.0:
            raise ValueError(f"DistillConfig.stop_success must be in (0, 1] (or None), got {self.stop_success}")

    def eligible(self, student_round: int) -> bool:
        """Whether round ``student_round``'s student has trained on at least
        ``stop_min_own_rounds`` beta-0 rounds (of rounds 0..student_round)."""
        return sum(self.beta(j) == 0.0 for j in range(student_round + 1)) >= self.stop_min_own_rounds

    def may_stop(self, student_round: int) -> bool:
        """Whether round ``student_round``'s student may stop the run on ``stop_success``."""
        return self.stop_success is not None and self.eligible(student_round)

    def beta(self, round_index: int) -> float:
        """Linear decay from beta_first (round 0) to beta_last (round min(beta_rounds,
        rounds) - 1), then beta_last."""
        span = min(self.beta_rounds or self.rounds, self.rounds)
        if span == 1:
            return self.beta_first if round_index == 0 or self.beta_rounds is None else self.beta_last
        frac = min(round_index / (span - 1), 1.0)
        return self.beta_first + (self.beta_last - self.beta_first) * frac

    def round_seeds(self, round_index: int) -> list[int]:
        base = self.seed * ROUND_SEED_STRIDE + round_index * 10_000
        return list(range(base, base + self.episodes_per_round))

    def to_dict(self) -> dict:
        return asdict(self)


# -- policies -------------------------------------------------------------------------


class DetectionGate:
    """The ``servo-gated`` teacher's box: the oracle box while the real detector has shown the
    gate (confidence >= ``threshold``) within the last ``memory`` decisions of the episode,
    else no box (the servo searches). A detector box where the oracle sees no gate (a false
    box) gives no box either."""

    def __init__(self, n_envs: int, threshold: float, memory: int) -> None:
        if memory < 1:
            raise ValueError(f"the detection gate's memory must be >= 1 decision, got {memory}")
        self.threshold, self.memory = threshold, memory
        self.since = np.full(n_envs, np.inf)

    def __call__(self, oracle: np.ndarray, detected: np.ndarray, starts: np.ndarray) -> np.ndarray:
        self.since[np.asarray(starts, bool)] = np.inf
        seen = detected[:, 0] >= self.threshold
        self.since = np.where(seen, 0.0, self.since + 1.0)
        keep = (self.since < self.memory) & (oracle[:, 0] > 0)
        return np.where(keep[:, None], oracle, 0.0).astype(np.float32)


class Teacher:
    """The teacher's action for a batch of env observations (its own privileged inputs)."""

    def __init__(self, spec: str, space, n_envs: int, detector: str | None, search: str = "spin",
                 threshold: str | float | None = None, escape: bool = False, camera: str = "square") -> None:
        from gatevision.nav.evaluate import model_policy, servo_policy

        self.name = spec
        if spec in SERVO_TEACHERS:  # the servo reads boxes in the env camera's terms (nav.servo.for_camera)
            servo_cfg = for_camera(ServoConfig(search=search, threshold=servo_threshold(threshold, detector),
                                               escape=escape), camera)
            servo = servo_policy(n_envs, servo_cfg)  # the sweep steers by imu[8]; the spin ignores it
        elif search != "spin" or threshold is not None or escape:
            raise ValueError(f"search={search!r} / threshold={threshold!r} / escape={escape} are for the servo "
                             f"teachers, not the controller {spec!r}")
        if spec == "servo":
            self.adapter = None
            self.act = lambda obs, starts: servo({"bbox": obs["oracle"], "depth": obs["depth"], "imu": obs["imu"]},
                                                 starts)
        elif spec in ("servo-detector", "servo-gated"):
            if detector is None:
                raise ValueError(f"teacher {spec!r} needs the detector (.onnx) whose box it reads")
            self.adapter = ObservationAdapter(get_feature("bbox"), space, detector, box_noise=BoxNoise(), spinning=False,
                                              camera=camera)
            if spec == "servo-detector":
                self.act = lambda obs, starts: servo(self.adapter(obs), starts)
            else:
                gate = DetectionGate(n_envs, servo_cfg.threshold, GATE_MEMORY)

                def gated(obs, starts):
                    detected = self.adapter(obs)["bbox"]  # also the escape's cue: what the student sees
                    return servo({"bbox": gate(obs["oracle"], detected, starts), "depth": obs["depth"],
                                  "imu": obs["imu"], "cue": detected}, starts)

                self.act = gated
        else:
            from gatevision.nav.sb3 import load_controller

            model, tcfg = load_controller(spec)
            if tcfg.camera != camera:
                raise ValueError(f"teacher {spec!r} was trained with the {tcfg.camera!r} camera, but the students' env "
                                 f"has the {camera!r} camera")
            self.adapter = ObservationAdapter(tcfg.spec, space, tcfg.detector or detector, box_noise=BoxNoise(),
                                              privileged=tcfg.critic == "privileged", camera=tcfg.camera)
            policy = model_policy(model)
            self.act = lambda obs, starts: policy(self.adapter(obs), starts)

    def __call__(self, obs: dict, starts: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(self.act(obs, starts), dtype=np.float32), -1.0, 1.0)


class _SpaceEnv(gym.Env):
    """Only the spaces, for building a student model without envs."""

    def __init__(self, observation_space, action_space) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        raise RuntimeError("a space-only env cannot be reset")

    def step(self, action):
        raise RuntimeError("a space-only env cannot be stepped")


# -- recording --------------------------------------------------------------------------


class _Recorder:
    """Per-env buffers of (what the student saw, teacher action, executed action)."""

    def __init__(self, n_envs: int, quality: int, faults: FaultPlan | None = None, max_frames: int = 0) -> None:
        self.quality = quality
        self.faults, self.max_frames = faults, max_frames
        """Faults shown to the student, and the most frames an episode can have (draws per episode)."""
        self.pending: dict[int, dict] = {}
        self.buffers: dict[int, dict] = {}
        self.episodes: list[dict] = []
        self.teacher_actions = np.zeros((n_envs, 4), np.float32)
        self.executed = np.zeros((n_envs, 4), np.float32)

    def begin(self, slot: int, seed: int, obs: dict, info: dict) -> None:
        self.pending[slot] = obs
        self.buffers[slot] = {"seed": seed, "frames": [], **{k: [] for k in ROUND_KEYS[:-1]}}
        if self.faults is not None and self.faults.faulted(seed):  # this episode's fault draws, to replay
            self.buffers[slot]["fault_draws"] = self.faults.draws(seed, self.max_frames)

    def student_box(self, box: np.ndarray) -> np.ndarray:
        """The batch of detector boxes with each faulted episode's fault of its current frame."""
        box = np.array(box, dtype=np.float32, copy=True)
        for slot, buf in self.buffers.items():
            if "fault_draws" in buf:
                i = len(buf["frames"])
                box[slot:slot + 1] = self.faults.apply(box[slot:slot + 1], buf["fault_draws"][i:i + 1])
        return box

    def _push(self, slot: int) -> None:
        obs, buf = self.pending[slot], self.buffers[slot]
        ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(obs["image"], cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, self.quality])
        if not ok:
            raise RuntimeError("JPEG encoding of a camera frame failed")
        buf["frames"].append(jpg.reshape(-1))
        for k in ("imu", "depth", "oracle", "privileged"):
            buf[k].append(np.asarray(obs[k], np.float32))
        buf["teacher_action"].append(self.teacher_actions[slot].copy())
        buf["executed_action"].append(self.executed[slot].copy())
        buf["episode_start"].append(len(buf["frames"]) == 1)

    def step(self, slot: int, obs: dict, reward: float, info: dict, done: bool) -> None:
        self._push(slot)
        self.pending[slot] = obs
        if done:
            buf = self.buffers.pop(slot)
            buf.update(outcome=str(info["outcome"]), length=len(buf["frames"]))
            self.episodes.append(buf)


def _pack_round(episodes: list[dict]) -> dict[str, np.ndarray]:
    episodes = sorted(episodes, key=lambda e: e["seed"])  # order independent of which env ran what
    frames = [f for e in episodes for f in e["frames"]]
    offsets = np.cumsum([0] + [len(f) for f in frames]).astype(np.int64)
    out = {"jpeg": np.concatenate(frames).astype(np.uint8) if frames else np.zeros(0, np.uint8), "offsets": offsets,
           "seeds": np.array([e["seed"] for e in episodes], np.int64),
           "lengths": np.array([e["length"] for e in episodes], np.int64),
           "faulted": np.array(["fault_draws" in e for e in episodes], bool)}
    for k in ROUND_KEYS[:-1]:
        dtype = bool if k == "episode_start" else np.float32
        out[k] = np.concatenate([np.asarray(e[k], dtype) for e in episodes])
    out["episode"] = np.concatenate([np.full(e["length"], i, np.int32) for i, e in enumerate(episodes)])
    return out


class DaggerData:
    """The aggregated DAgger data of a run folder: one ``round_NNN.npz`` per round."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.rounds: list[dict[str, np.ndarray]] = []

    def path(self, r: int) -> Path:
        return self.folder / f"round_{r:03d}.npz"

    def write(self, r: int, data: dict[str, np.ndarray]) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / f".round_{r:03d}.tmp.npz"
        np.savez(tmp, **data)
        tmp.replace(self.path(r))

    def load(self, r: int) -> dict[str, np.ndarray]:
        try:
            with np.load(self.path(r)) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(f"DAgger data {str(self.path(r))!r} is unreadable ({exc}); delete it to roll out that "
                             f"round again") from None

    def episodes(self) -> list[tuple[int, int]]:
        """(round, episode) of every recorded episode."""
        return [(r, e) for r, d in enumerate(self.rounds) for e in range(len(d["lengths"]))]

    def frames(self) -> int:
        return int(sum(len(d["episode"]) for d in self.rounds))

    def nbytes(self) -> int:
        return int(sum(sum(v.nbytes for v in d.values()) for d in self.rounds))

    def episode(self, r: int, e: int) -> dict[str, np.ndarray]:
        d = self.rounds[r]
        start = int(d["lengths"][:e].sum())
        sl = slice(start, start + int(d["lengths"][e]))
        out = {k: d[k][sl] for k in ROUND_KEYS}
        out["seed"] = int(d["seeds"][e])
        out["faulted"] = bool(d["faulted"][e]) if "faulted" in d else False  # rounds before FaultPlan: none
        offs = d["offsets"][sl.start:sl.stop + 1]
        out["frames"] = [d["jpeg"][offs[i]:offs[i + 1]] for i in range(len(offs) - 1)]
        return out


def decode(frames: list[np.ndarray]) -> np.ndarray:
    return np.stack([cv2.cvtColor(cv2.imdecode(f, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB) for f in frames])


# -- training ---------------------------------------------------------------------------


CACHE_BYTES = 4 << 30
"""RAM for the students' precomputed inputs (see ``_Featurizer``)."""
DETECTOR_CHUNK = 64
"""Frames per detector call when the student's inputs are recomputed for training."""


class _Featurizer:
    """Recorded episodes -> the student's inputs (batched detector calls). The inputs are
    computed once per frame and kept in RAM (a ``basic`` student's 4096-float vector is 164 MB
    per 10k frames) up to :data:`CACHE_BYTES`; beyond it they are recomputed from the JPEG
    frames at every use. A student that reads pixels (``conv``, ``conv-bb``) keeps its other
    inputs (the detector's box: 20 bytes a frame) in the cache and decodes only the frames
    again: the detector runs once per recorded frame, not once per epoch."""

    def __init__(self, adapter: ObservationAdapter, faults: FaultPlan | None = None) -> None:
        self.adapter = adapter
        self.faults = faults
        """Replays the recorded episodes' detector faults on the recomputed box (None: the clean box)."""
        self.keeps_image = adapter.spec.keeps_image
        self.cache: dict[tuple[int, int], dict[str, np.ndarray]] = {}
        self.cached_bytes = 0

    def __call__(self, data: DaggerData, keys: list[tuple[int, int]]) -> list[dict[str, np.ndarray]]:
        todo = [k for k in keys if k not in self.cache]
        out = {}
        if todo:
            eps = [data.episode(*k) for k in todo]
            images = decode([f for e in eps for f in e["frames"]])
            obs = {"image": images, "imu": np.concatenate([e["imu"] for e in eps]),
                   "depth": np.concatenate([e["depth"] for e in eps])}
            # the detector in chunks: its activations for a whole minibatch of episodes (a
            # thousand frames) would take gigabytes, and ONNX Runtime's arena keeps the peak
            parts = [self.adapter({k: v[i:i + DETECTOR_CHUNK] for k, v in obs.items()})
                     for i in range(0, len(images), DETECTOR_CHUNK)]
            feats = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
            start = 0
            for k, e in zip(todo, eps):
                n = len(e["imu"])
                out[k] = {name: v[start:start + n] for name, v in feats.items()}
                if e["faulted"] and self.faults is not None:
                    out[k]["bbox"] = self.faults.apply(out[k]["bbox"], self.faults.draws(e["seed"], n))
                out[k]["teacher_action"] = e["teacher_action"]
                start += n
                kept = {name: v for name, v in out[k].items() if name != "image"}
                size = sum(v.nbytes for v in kept.values())
                if self.cached_bytes + size <= CACHE_BYTES:
                    self.cache[k] = kept
                    self.cached_bytes += size
        if self.keeps_image:  # the cached episodes' frames, decoded again (no detector call)
            again = [k for k in keys if k not in out]
            if again:
                eps = [data.episode(*k) for k in again]
                images = decode([f for e in eps for f in e["frames"]])
                start = 0
                for k, e in zip(again, eps):
                    n = len(e["imu"])
                    out[k] = {**self.cache[k], "image": images[start:start + n]}
                    start += n
        return [out[k] if k in out else self.cache[k] for k in keys]


def _pad(episodes: list[dict[str, np.ndarray]]) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """(T, B, ...) tensors, zero-padded, and the (T, B) mask of real steps."""
    t_max, b = max(len(e["teacher_action"]) for e in episodes), len(episodes)
    out = {}
    for k in episodes[0]:
        shape = episodes[0][k].shape[1:]
        arr = np.zeros((t_max, b, *shape), dtype=episodes[0][k].dtype)
        for i, e in enumerate(episodes):
            arr[:len(e[k]), i] = e[k]
        out[k] = torch.as_tensor(arr)
    mask = torch.zeros(t_max, b)
    for i, e in enumerate(episodes):
        mask[:len(e["teacher_action"]), i] = 1.0
    return out, mask


def episode_weights(mask: torch.Tensor, tbptt: int) -> torch.Tensor:
    """Per-step loss weights of ``loss_weighting='episode'`` for a (T, B) mask: 1 / (the
    episode's length x B) x the batch's number of BPTT chunks, so each episode's weights sum
    to chunks / B and the chunks' losses of a batch average to the mean over its episodes of
    each episode's mean error, whatever their lengths."""
    n_chunks = -(-mask.shape[0] // tbptt)
    return mask / mask.sum(0, keepdim=True).clamp(min=1.0) / mask.shape[1] * n_chunks


def _cut_short(row: dict, cfg: DistillConfig) -> bool:
    """Whether a saved round's training stopped before ``cfg.epochs`` (the time cap bound: the only
    way ``train_student`` stops early; ``epochs`` cannot change on resume)."""
    return len(row.get("losses", [])) < cfg.epochs


def _forget_round(out: Path, history: list[dict], r: int, cfg: DistillConfig) -> None:
    """Undo round ``r``'s training on disk (its rollouts stay): ``rounds.json`` without it,
    ``student.zip`` back to round ``r - 1``'s student (none before round 1), and
    ``best_student.zip`` chosen again from the remaining rounds (by validation, else by the next
    round's student-only rollouts; none left: removed)."""
    (out / "rounds.json").write_text(json.dumps(history, indent=2) + "\n")
    (out / f"student_round_{r:03d}.zip").unlink(missing_ok=True)
    if r > 0:
        shutil.copyfile(out / f"student_round_{r - 1:03d}.zip", out / "student.zip")
    else:
        (out / "student.zip").unlink(missing_ok=True)
    best = _best_round(history, cfg)
    if best is not None:
        shutil.copyfile(out / f"student_round_{best[0]:03d}.zip", out / "best_student.zip")
    else:
        (out / "best_student.zip").unlink(missing_ok=True)


def _best_round(history: list[dict], cfg: DistillConfig) -> tuple[int, dict, str] | None:
    """The kept student's round, its scores and what chose it: the best validation (success, then
    SPL), else the best of the next round's student-only rollouts; on a tie the student with
    ``cfg.stop_min_own_rounds`` of its own rounds, then the first of equals. None: no round was
    scored."""
    scored = [(h["round"], h["validation"]) for h in history if h.get("validation")]
    if scored:
        return (*max(scored, key=lambda rv: (rv[1]["success_rate"], rv[1]["spl"], cfg.eligible(int(rv[0])), -rv[0])),
                "validation")
    rolled = [(h["round"], h["student_rollout"]) for h in history if h.get("student_rollout")]
    if rolled:
        return (*max(rolled, key=lambda rv: (rv[1]["success_rate"], cfg.eligible(int(rv[0])), -rv[0])),
                "next round's student-only rollouts")
    return None


def train_student(policy, data: DaggerData, featurize: _Featurizer, cfg: DistillConfig, round_index: int,
                  deadline: float | None = None, progress=None) -> dict:
    """``cfg.epochs`` passes of truncated BPTT over all recorded episodes (or, each pass, a seeded
    draw of ``cfg.train_episodes`` of them): masked MSE between the actor's mean action and the
    teacher's. Returns the mean loss per epoch."""
    from gatevision.nav.sb3 import action_mean_sequence

    rng = np.random.default_rng([cfg.seed, round_index, 1])
    torch.manual_seed(cfg.seed * 1000 + round_index)
    opt = torch.optim.Adam([p for n, p in policy.named_parameters() if _actor_param(n)], lr=cfg.learning_rate)
    keys = data.episodes()
    losses = []
    policy.set_training_mode(True)
    hidden = policy.lstm_actor.hidden_size
    for _ in range(cfg.epochs):
        if deadline is not None and time.perf_counter() > deadline:
            break
        order = rng.permutation(len(keys))[:cfg.train_episodes]  # None: all of them
        total, count = 0.0, 0.0
        for s in range(0, len(order), cfg.batch_episodes):
            batch = [keys[i] for i in order[s:s + cfg.batch_episodes]]
            obs, mask = _pad(featurize(data, batch))
            target = obs.pop("teacher_action")
            b = mask.shape[1]
            n_chunks = -(-mask.shape[0] // cfg.tbptt)
            weight = episode_weights(mask, cfg.tbptt) if cfg.loss_weighting == "episode" else None
            state = (torch.zeros(1, b, hidden), torch.zeros(1, b, hidden))
            for t0 in range(0, mask.shape[0], cfg.tbptt):
                sl = slice(t0, t0 + cfg.tbptt)
                m = mask[sl]
                if m.sum() == 0:
                    break
                mean, state = action_mean_sequence(policy, {k: v[sl] for k, v in obs.items()}, state)
                err = ((mean.reshape(*m.shape, -1) - target[sl]) ** 2).sum(-1)
                if weight is None:
                    loss = (err * m).sum() / m.sum() / 4.0
                else:
                    loss = (err * weight[sl]).sum() / 4.0
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
                opt.step()
                state = (state[0].detach(), state[1].detach())
                if weight is None:  # the epoch's loss: the mean over steps, or over episodes
                    total += loss.item() * float(m.sum())
                    count += float(m.sum())
                else:
                    total += loss.item() / n_chunks * b
            if weight is not None:
                count += b
            if progress is not None:
                progress.update(len(batch))
        losses.append(total / max(count, 1.0))
    policy.set_training_mode(False)
    return {"losses": losses}


def _actor_param(name: str) -> bool:
    return name.startswith(("features_extractor.", "pi_features_extractor.", "lstm_actor.", "mlp_extractor.policy_net",
                            "action_net."))


# -- the run ----------------------------------------------------------------------------


def student_train_config(cfg: DistillConfig, image_size: int):
    """The NavTrainConfig the student is saved with (what ``eval`` and ``train --init-from`` read)."""
    from gatevision.nav.train import PPO_PRESETS, NavTrainConfig

    env = NavEnvConfig(reward_form=cfg.reward_form, start=cfg.start, image_size=image_size,
                       episode_steps=cfg.episode_steps, camera=cfg.camera)
    return NavTrainConfig(features=cfg.features, detector=cfg.detector, env=env,
                          ppo=replace(PPO_PRESETS["cpu"], lstm_hidden=cfg.lstm_hidden), seed=cfg.seed,
                          cnn_pool=cfg.cnn_pool, cnn_norm=cfg.cnn_norm)


def distill(cfg: DistillConfig, out: str | Path, *, resume: bool = False, overwrite: bool = False,
            progress: bool = True, teacher=None) -> dict:
    """Run DAgger; ``teacher`` (a ``Teacher``-like callable ``(env_obs, starts) -> actions``)
    replaces ``cfg.teacher`` from Python. Writes ``student.zip`` (after the last finished round), ``student_round_NNN.zip``,
    ``data/``, ``rounds.json``, ``distill_config.json``, ``tb/``, ``summary.json``."""
    from gatevision.nav import sb3
    from gatevision.tinyyolo.runtime import detector_input_size

    out = Path(out)
    cfg_path = out / "distill_config.json"
    if cfg_path.exists() and not (resume or overwrite):
        raise FileExistsError(f"{str(out)!r} already holds a distillation run; pass --resume to continue it or "
                              f"--overwrite to start again")
    as_saved: dict = {}
    if resume and cfg_path.exists():
        saved = json.loads(cfg_path.read_text())
        free = {"rounds", "minutes", "beta_last", "stop_success", "stop_min_own_rounds", "score_last"}
        defaults = {f.name: f.default for f in dataclasses.fields(DistillConfig)}  # keys added since: defaults
        wanted = json.loads(json.dumps(cfg.to_dict()))  # tuples as lists, as they come back from disk
        defaults = json.loads(json.dumps(defaults, default=str))
        paths = {"detector", "teacher"}  # the same file named from another folder is the same setting
        diffs = [k for k, v in wanted.items() if k not in free and saved.get(k, defaults.get(k)) != v
                 and not (k in paths and same_path(saved.get(k), v, cfg_path))]
        if diffs:
            raise ValueError(f"--resume: the run in {str(out)!r} used other settings ({', '.join(diffs)}); resume with "
                             f"its own settings (see distill_config.json) or start a new run")
        rounds_file = out / "rounds.json"
        if rounds_file.exists():
            changed = [(h["round"], h["beta"], cfg.beta(h["round"])) for h in json.loads(rounds_file.read_text())
                       if "beta" in h and not np.isclose(h["beta"], cfg.beta(h["round"]))]
            if changed:  # e.g. beta_rounds > rounds: more rounds stretch the decay over rounds already rolled out
                r, was, now = changed[0]
                raise ValueError(f"--resume: with rounds={cfg.rounds} the beta schedule gives round {r} beta {now:.3f}, but "
                                 f"it was rolled out at beta {was:.3f} (beta_rounds={cfg.beta_rounds} spans min(beta_rounds, "
                                 f"rounds) rounds), so the resumed run would not be the straight run of {cfg.rounds} rounds; "
                                 f"start a new run, or resume a run whose rounds >= beta_rounds")
        as_saved = {k: saved[k] for k in paths if k in saved and saved[k] != getattr(cfg, k)}  # kept in the file
    if cfg.detector is None:
        raise ValueError(f"feature configuration {cfg.features!r} needs a detector (.onnx): pass --detector")
    if teacher is None and cfg.teacher not in SERVO_TEACHERS and not Path(cfg.teacher).is_file():
        raise FileNotFoundError(f"teacher {cfg.teacher!r} does not exist (a controller .zip, or one of "
                                f"{', '.join(SERVO_TEACHERS)})")
    image_size = cfg.image_size or detector_input_size(cfg.detector)
    if overwrite and not resume:  # only once the teacher and detector are checked: a mistyped flag removes nothing
        for p in [*out.glob("student*.zip"), out / "best_student.zip", *(out / "data").glob("round_*.npz"),
                  out / "rounds.json", out / "summary.json"]:
            p.unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    cfg_path.write_text(json.dumps({**cfg.to_dict(), **as_saved}, indent=2) + "\n")
    from gatevision.nav.robust import randomization

    env_cfg = NavEnvConfig(image_size=image_size, oracle=True, privileged=True, reward_form=cfg.reward_form,
                           start=cfg.start, episode_steps=cfg.episode_steps, camera=cfg.camera,
                           randomize=randomization(env_randomize(cfg.randomize)))
    space = GateNavEnv.observation_space_for(env_cfg)
    spec = get_feature(cfg.features)
    adapter = ObservationAdapter(spec, space, cfg.detector, spinning=False, camera=cfg.camera)
    train_cfg = student_train_config(cfg, image_size)
    student = sb3.build_model(train_cfg, _SpaceEnv(adapter.observation_space, _action_space()), device="cpu")
    data = DaggerData(out / "data")
    history = json.loads((out / "rounds.json").read_text()) if resume and (out / "rounds.json").exists() else []
    if history and _cut_short(history[-1], cfg):
        # the time cap stopped that round's training: train it again in full from the round before's
        # student (its rollouts stay on disk and are reused), so a resumed run is the uncapped one
        cut = history.pop()
        print(f"--resume: round {cut['round']}'s training was cut by the time limit after "
              f"{len(cut.get('losses', []))} of {cfg.epochs} epochs; training it again in full", flush=True)
        _forget_round(out, history, cut["round"], cfg)
    done_rounds = len(history)
    for r in range(done_rounds):
        data.rounds.append(data.load(r))
    if done_rounds:
        student.policy.load_state_dict(sb3.RecurrentPPO.load(out / f"student_round_{done_rounds - 1:03d}.zip",
                                                             device="cpu").policy.state_dict())
    faults = FaultPlan(cfg.randomize)
    featurize = _Featurizer(adapter, faults)
    writer = _writer(out / "tb")
    t_start = time.perf_counter()
    deadline = t_start + cfg.minutes * 60 if cfg.minutes else None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=(cfg.rounds + cfg.score_last) * cfg.episodes_per_round,
                   initial=done_rounds * cfg.episodes_per_round,
                   unit="episode", desc=f"distill {cfg.features}", dynamic_ncols=True)
    stopped_by_time = False
    stopped_by_success = _reached(cfg, history)
    if not stopped_by_success:  # resumed with a stricter bar (or none): the old stop no longer holds
        for h in history:
            h.pop("stopped_here", None)

    def rolled_out(r: int) -> tuple[dict, float]:
        """Round ``r``'s rollouts and their success rate (from disk when an interrupted or a
        score-last run left them: the same data, not rolled out again)."""
        if data.path(r).exists():
            round_data = data.load(r)
        else:
            round_data = _rollout(cfg, env_cfg, space, adapter, student, r, cfg.beta(r), bar, teacher, faults)
            data.write(r, round_data)
        return round_data, _outcomes(round_data)

    def free_score(r: int, round_data: dict, outcomes: float) -> bool:
        """Round ``r``'s pure-student rollouts were round ``r - 1``'s student alone, deterministic,
        on fresh seeded episodes: its validation, for free. True: it passed ``stop_success``
        (it is kept, and round ``r`` is not trained on; its data stays on disk)."""
        history[-1]["student_rollout"] = {"success_rate": outcomes, "episodes": int(len(round_data["lengths"]))}
        best = _best_round(history, cfg)  # the one rule, also used for the summary
        if best is not None and best[0] == r - 1:
            shutil.copyfile(out / f"student_round_{r - 1:03d}.zip", out / "best_student.zip")
        passed = cfg.may_stop(r - 1) and outcomes >= cfg.stop_success
        if passed:
            history[-1]["stopped_here"] = True
            if bar is not None:
                bar.write(f"round {r}: the round-{r - 1} student alone passed {outcomes:.3f} >= "
                          f"stop_success {cfg.stop_success}: stopping")
        return passed

    try:
        for r in range(done_rounds, cfg.rounds):
            if stopped_by_success:
                break
            if deadline is not None and time.perf_counter() > deadline:
                stopped_by_time = True
                break
            t0 = time.perf_counter()
            beta = cfg.beta(r)
            round_data, outcomes = rolled_out(r)
            data.rounds.append(round_data)
            if beta == 0.0 and history and not cfg.validation_episodes and free_score(r, round_data, outcomes):
                (out / "rounds.json").write_text(json.dumps(history, indent=2) + "\n")
                stopped_by_success = True
                break
            t1 = time.perf_counter()
            fit = train_student(student.policy, data, featurize, cfg, r, deadline=deadline)
            with torch.no_grad():
                student.policy.log_std.fill_(cfg.student_log_std)
            meta = {"distill": {"round": r, "config": cfg.to_dict()}}
            sb3.save_controller(student, out / f"student_round_{r:03d}.zip", train_cfg, extra=meta)
            sb3.save_controller(student, out / "student.zip", train_cfg, extra=meta)
            validation = _validate(student, train_cfg, cfg) if cfg.validation_episodes else None
            row = {"round": r, "beta": beta, "episodes": int(len(round_data["lengths"])),
                   "frames": int(len(round_data["episode"])), "total_frames": data.frames(),
                   "faulted_episodes": int(round_data["faulted"].sum()) if "faulted" in round_data else 0,
                   "data_mb": data.nbytes() / 2 ** 20, "success_rate": outcomes,
                   "teacher_student_gap": float(np.abs(round_data["teacher_action"] - round_data["executed_action"]).mean()),
                   "losses": fit["losses"], "epochs_done": len(fit["losses"]), "rollout_s": t1 - t0,
                   "train_s": time.perf_counter() - t1}
            if len(fit["losses"]) < cfg.epochs:  # the cap bound mid-training: --resume trains it again
                row["cut_by_time_limit"] = True
                stopped_by_time = True
            if validation is not None:
                row["validation"] = validation
                if cfg.may_stop(r) and validation["success_rate"] >= cfg.stop_success:
                    row["stopped_here"] = True
                    stopped_by_success = True
            history.append(row)
            if validation is not None:
                best = _best_round(history, cfg)  # the one rule, as on the free score
                if best is not None and best[0] == r:
                    shutil.copyfile(out / f"student_round_{r:03d}.zip", out / "best_student.zip")
            (out / "rounds.json").write_text(json.dumps(history, indent=2) + "\n")
            for key in ("beta", "success_rate", "total_frames", "teacher_student_gap"):
                writer.add_scalar(f"distill/{key}", row[key], r)
            if fit["losses"]:
                writer.add_scalar("distill/loss", fit["losses"][-1], r)
            if bar is not None:
                bar.write(f"round {r}: beta {beta:.2f}, {row['frames']} frames (total {row['total_frames']}), "
                          f"rollout success {outcomes:.2f}, loss {fit['losses'][-1] if fit['losses'] else float('nan'):.4f}")
        last = cfg.rounds
        if (cfg.score_last and len(history) == last and "student_rollout" not in history[-1]
                and not stopped_by_time and not stopped_by_success):
            if deadline is not None and time.perf_counter() > deadline:
                stopped_by_time = True
            else:  # the last student alone on round `last`'s episodes (beta 0: DistillConfig checks it)
                round_data, outcomes = rolled_out(last)
                stopped_by_success = free_score(last, round_data, outcomes)
                (out / "rounds.json").write_text(json.dumps(history, indent=2) + "\n")
                if bar is not None:
                    bar.write(f"score-last: round {last - 1}'s student alone: success {outcomes:.2f} on round "
                              f"{last}'s episodes (data/round_{last:03d}.npz, kept for a resume with more rounds)")
    finally:
        if bar is not None:
            bar.close()
        writer.close()
    summary = {"rounds_done": len(history), "frames": data.frames(), "data_mb": data.nbytes() / 2 ** 20,
               "minutes": (time.perf_counter() - t_start) / 60, "stopped_by_time_limit": stopped_by_time,
               "stopped_by_success": stopped_by_success,
               "student": str(out / "student.zip") if history else None, "image_size": image_size,
               "teacher": cfg.teacher, "features": cfg.features, "last_round": history[-1] if history else None}
    best = _best_round(history, cfg)
    if best is not None:
        best_round, scores, by = best
        # the file follows the history's choice (a resume may change stop_min_own_rounds, which
        # breaks ties differently, without scoring a new round)
        chosen = out / f"student_round_{best_round:03d}.zip"
        if chosen.exists():
            shutil.copyfile(chosen, out / "best_student.zip")
        summary.update(best_round=best_round, best_validation=scores, best_by=by,
                       best_student=str(out / "best_student.zip"))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


VALIDATION_SEED = 900_000
"""First seed of the per-round validation episodes (no rollout, selection or evaluation range
of this project reaches it)."""


def chosen_student(run: str | Path) -> Path:
    """The student a distillation run offers: ``best_student.zip`` (the best validated round)
    when the run has one, else ``student.zip`` (the last round)."""
    run = Path(run)
    best = run / "best_student.zip"
    return best if best.is_file() else run / "student.zip"


def _validate(student, train_cfg, cfg: DistillConfig) -> dict:
    """The student alone, deterministic, on the validation seeds: success rate and SPL."""
    from gatevision.nav.evaluate import evaluate_policy, model_policy

    s = evaluate_policy(model_policy(student), train_cfg, episodes=cfg.validation_episodes, seed=VALIDATION_SEED,
                        n_envs=cfg.n_envs)["summary"]
    return {"success_rate": s["success_rate"], "spl": s["spl"], "episodes": s["episodes"], "q_M": s["q_M"],
            "timeouts": s["timeouts"]}


def _reached(cfg: DistillConfig, history: list[dict]) -> bool:
    """Whether a finished run's history already stopped on ``cfg.stop_success`` (and
    ``cfg.stop_min_own_rounds``: a resume that asks for more of the student's own rounds goes on)."""
    if cfg.stop_success is None:
        return False
    return any(h.get("stopped_here") and cfg.may_stop(int(h["round"])) and (h.get("validation") or h.get(
        "student_rollout") or {}).get("success_rate", -1.0) >= cfg.stop_success for h in history)




def _action_space():
    return gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)


def _outcomes(round_data: dict) -> float:
    """Success rate of a round's rollouts (the mixture of student and teacher that drove)."""
    return float(np.mean(round_data["success"])) if len(round_data["success"]) else float("nan")


def _rollout(cfg: DistillConfig, env_cfg: NavEnvConfig, space, adapter: ObservationAdapter, student, r: int,
             beta: float, bar, teacher=None, faults: FaultPlan | None = None) -> dict[str, np.ndarray]:
    from gatevision.nav.evaluate import model_policy

    rng = np.random.default_rng([cfg.seed, r, 0])
    recorder = _Recorder(cfg.n_envs, cfg.jpeg_quality, faults if faults is not None and faults.active else None,
                         max_frames=cfg.episode_steps + 1)  # >= decisions + 1 (a decision is >= 1 physics step)
    teacher = teacher or Teacher(cfg.teacher, space, cfg.n_envs, cfg.detector, cfg.teacher_search,
                                cfg.teacher_threshold, cfg.teacher_escape, cfg.camera)
    student_act = model_policy(student)

    def act(obs: dict, starts: np.ndarray) -> np.ndarray:
        t = teacher(obs, starts)
        seen = adapter(obs)
        if recorder.faults is not None:  # the teacher read the clean box; the student sees the faults
            seen["bbox"] = recorder.student_box(seen["bbox"])
        s = np.clip(student_act(seen, starts), -1.0, 1.0)
        use_teacher = rng.random(len(t)) < beta
        executed = np.where(use_teacher[:, None], t, s).astype(np.float32)
        recorder.teacher_actions[:] = t
        recorder.executed[:] = executed
        return executed

    with EnvPool(env_cfg, cfg.n_envs, subprocess=cfg.n_envs > 1) as pool:
        run_episodes(pool, cfg.round_seeds(r), act, recorder, progress=bar)
    packed = _pack_round(recorder.episodes)
    order = sorted(recorder.episodes, key=lambda e: e["seed"])
    packed["success"] = np.array([e["outcome"] == "success" for e in order])
    return packed


def _writer(path: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as exc:  # tensorboard is a declared dependency: say so instead of logging nowhere
        raise RuntimeError(f"TensorBoard logging needs the 'tensorboard' package ({exc}); reinstall gatevision") from exc
    return SummaryWriter(str(path))
