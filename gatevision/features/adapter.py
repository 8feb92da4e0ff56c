"""From the env's observations to the policy's: detector taps, the oracle box (with an
optional model of the detector's errors), and the image only where the CNN needs it.

Works on batches (dicts of arrays with a leading env axis), so the detector runs once per
step for all environments. Knows the env only by its observation keys (``image``,
``oracle``, ``imu``, ``depth``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from gatevision.features.batch import DetectorFeaturizer
from gatevision.features.registry import FeatureSpec

PRIVILEGED_KEYS = ("oracle", "privileged")
"""Env observation keys a privileged (asymmetric) critic reads: the true box [C, x, y, w, h]
and the vehicle's state in the gate frame (``GateNavEnv``'s ``privileged`` key)."""


@dataclass(frozen=True)
class BoxNoise:
    """A model of the detector's errors, applied to the oracle box when training on
    ``oracle-bb`` (all zero: the exact box). Defaults of ``measured()`` come from the CPU
    detector's test-set errors (see docs/RESULTS.md)."""

    centre_std: float = 0.0
    """Gaussian noise on x, y (image fractions)."""
    size_std: float = 0.0
    """Relative gaussian noise on w, h."""
    miss_prob: float = 0.0
    """Probability that a visible gate is reported with low confidence."""
    false_prob: float = 0.0
    """Probability of a confident random box when the gate is not in view."""

    @classmethod
    def measured(cls) -> "BoxNoise":
        """The rounded error model the teacher trains with (the main job's ``--box-noise
        measured``). ``scripts/measure_box_noise.py`` derives one with ``fit`` from a detector
        on a labelled split: the shipped detector on the main job's seed-1 split gives centre
        0.017, size 0.133, miss 0.010, false 0.015 (benchmarks/results/box_noise.json), so
        these values are pessimistic on misses and false boxes and optimistic on size."""
        return cls(centre_std=0.02, size_std=0.08, miss_prob=0.04, false_prob=0.02)

    @classmethod
    def fit(cls, pred: np.ndarray, truth: list[np.ndarray], threshold: float) -> tuple["BoxNoise", dict]:
        """The error model of a detector from its ``bbox`` outputs ``pred`` (N, 5: C, x, y, w,
        h) on N labelled images (``truth``: per image an (k, 4) array of [cx, cy, w, h], k <= 1
        for the one gate). Centre std: over both axes of the detected positives; size std: of
        w_pred / w_true - 1 and h_pred / h_true - 1; miss: share of positives with C below
        ``threshold``; false: share of negatives with C at or above it. Returns the model and
        the counts it rests on."""
        pred = np.asarray(pred, dtype=np.float64)
        if pred.ndim != 2 or pred.shape[1] != 5 or len(pred) != len(truth):
            raise ValueError(f"pred must be (N, 5) for the N={len(truth)} labelled images, got {pred.shape}")
        positive = np.array([len(t) > 0 for t in truth])
        hit = pred[:, 0] >= threshold
        centre, size = [], []
        for p, t, h in zip(pred, truth, hit):
            if len(t) and h:
                cx, cy, w, hh = np.asarray(t, dtype=np.float64)[0]
                centre += [p[1] - cx, p[2] - cy]
                size += [p[3] / w - 1.0, p[4] / hh - 1.0]
        n_pos, n_neg = int(positive.sum()), int((~positive).sum())
        if n_pos == 0 or n_neg == 0:
            raise ValueError(f"need positives and negatives to fit, got {n_pos} and {n_neg}")
        model = cls(centre_std=float(np.std(centre)) if centre else 0.0, size_std=float(np.std(size)) if size else 0.0,
                    miss_prob=float((positive & ~hit).sum() / n_pos), false_prob=float((~positive & hit).sum() / n_neg))
        return model, {"positives": n_pos, "negatives": n_neg, "detected_positives": len(centre) // 2,
                       "centre_mean": float(np.mean(centre)) if centre else 0.0,
                       "size_mean": float(np.mean(size)) if size else 0.0, "threshold": float(threshold)}

    @property
    def active(self) -> bool:
        return any(v > 0 for v in (self.centre_std, self.size_std, self.miss_prob, self.false_prob))

    def apply(self, boxes: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        b = boxes.astype(np.float32).copy()
        seen = b[:, 0] > 0.5
        n = len(b)
        b[:, 1:3] += rng.normal(0.0, self.centre_std, (n, 2)) * seen[:, None]
        b[:, 3:5] *= 1.0 + rng.normal(0.0, self.size_std, (n, 2)) * seen[:, None]
        miss = seen & (rng.random(n) < self.miss_prob)
        b[miss, 0] = rng.uniform(0.0, 0.3, miss.sum())
        false = ~seen & (rng.random(n) < self.false_prob)
        if false.any():
            b[false] = np.column_stack([rng.uniform(0.5, 1.0, false.sum()), rng.random((false.sum(), 2)),
                                        rng.uniform(0.05, 0.4, (false.sum(), 2))])
        return np.clip(b, 0.0, 1.0)

    def apply_faults(self, boxes: np.ndarray, draws: np.ndarray) -> np.ndarray:
        """Only the misses and false boxes of :meth:`apply`, from given uniform draws
        (``draws``: (N, FAULT_DRAWS) in [0, 1), one row per box: miss test, miss confidence,
        false test, false confidence, x, y, w, h), so that the same faults can be replayed on
        the same frames later (distillation records frames, not boxes). A box with C > 0.5 is
        missed when its miss test < ``miss_prob`` (C becomes 0.3 x u); one without is replaced
        by a false box when its false test < ``false_prob`` (C in [0.5, 1), w, h in [0.05, 0.4))."""
        b = boxes.astype(np.float32).copy()
        u = np.asarray(draws, dtype=np.float64)
        if u.shape != (len(b), FAULT_DRAWS):
            raise ValueError(f"fault draws must be ({len(b)}, {FAULT_DRAWS}) for {len(b)} boxes, got {u.shape}")
        seen = b[:, 0] > 0.5
        miss = seen & (u[:, 0] < self.miss_prob)
        b[miss, 0] = 0.3 * u[miss, 1]
        false = ~seen & (u[:, 2] < self.false_prob)
        b[false] = np.column_stack([0.5 + 0.5 * u[false, 3], u[false, 4:6], 0.05 + 0.35 * u[false, 6:8]])
        return np.clip(b, 0.0, 1.0)


FAULT_DRAWS = 8
"""Uniform draws per box of :meth:`BoxNoise.apply_faults`."""


class ObservationAdapter:
    """Maps batched env observations to the keys a feature configuration feeds the policy:
    ``imu``, ``depth`` always; ``bbox`` (detector or oracle), ``basic``/``raw`` (flattened
    maps), ``image`` (for the CNN); with ``privileged=True`` also the env's ``oracle`` and
    ``privileged`` keys unchanged, for an asymmetric critic (the actor never reads them)."""

    def __init__(self, spec: FeatureSpec, env_space: spaces.Dict, detector: str | None = None,
                 box_noise: BoxNoise | None = None, seed: int = 0, threads: int | None = None,
                 privileged: bool = False, spinning: bool = True, detector_faults: BoxNoise | None = None,
                 camera: str | None = None) -> None:
        self.spec = spec
        self.privileged = privileged
        self.box_noise = box_noise or BoxNoise()
        self.detector_faults = detector_faults or BoxNoise()
        """Misses and false boxes added to the real detector's box (robustness suite)."""
        self.rng = np.random.default_rng(seed)
        keys = set(env_space.spaces)
        if spec.needs_image and "image" not in keys:
            raise ValueError(f"feature configuration {spec.name!r} needs camera images: build the env with image_size")
        if spec.is_oracle and "oracle" not in keys:
            raise ValueError("feature configuration 'oracle-bb' needs the env's oracle key (oracle=True)")
        self.featurizer = None
        if spec.needs_detector:
            if detector is None:
                raise ValueError(f"feature configuration {spec.name!r} needs a detector (.onnx or .pt): pass --detector")
            self.featurizer = DetectorFeaturizer(spec, detector, int(env_space["image"].shape[0]), threads=threads,
                                                 spinning=spinning)
            trained = self.featurizer.detector.camera
            if camera is not None and trained != camera:
                raise ValueError(f"camera mismatch: the detector {str(detector)!r} was trained on {trained!r}-camera "
                                 f"images but the env renders through the {camera!r} camera; a detector and a "
                                 f"controller must be trained and evaluated with the same camera (pass --camera "
                                 f"{trained} or a detector trained with --camera {camera})")
        out = {"imu": env_space["imu"], "depth": env_space["depth"]}
        if spec.reads_box:
            out["bbox"] = spaces.Box(0.0, 1.0, shape=(5,), dtype=np.float32)
        if spec.reads_map:
            out[spec.vision] = spaces.Box(0.0, np.inf, shape=(self.featurizer.sizes[spec.vision],), dtype=np.float32)
        if spec.keeps_image:
            out["image"] = env_space["image"]
        if privileged:
            missing = [k for k in PRIVILEGED_KEYS if k not in keys]
            if missing:
                raise ValueError(f"a privileged critic needs the env keys {missing}: build the env with oracle=True "
                                 f"and privileged=True")
            for k in PRIVILEGED_KEYS:
                out[k] = env_space[k]
        self.observation_space = spaces.Dict(out)

    def __call__(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = {"imu": obs["imu"], "depth": obs["depth"]}
        if self.featurizer is not None:
            out.update(self.featurizer(obs["image"]))
            if self.detector_faults.active and "bbox" in out:
                out["bbox"] = self.detector_faults.apply(out["bbox"], self.rng)
        if self.spec.is_oracle:
            box = obs["oracle"]
            out["bbox"] = self.box_noise.apply(box, self.rng) if self.box_noise.active else box.astype(np.float32)
        if self.spec.keeps_image:
            out["image"] = obs["image"]
        if self.privileged:
            out.update({k: obs[k].astype(np.float32) for k in PRIVILEGED_KEYS})
        return {k: out[k] for k in self.observation_space.spaces}
