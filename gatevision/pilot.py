"""``GatePilot``: the onboard loop without SB3 or gymnasium. A camera frame, the IMU and the
depth sensor in, a velocity command out; the detector and the exported policy
(``gatevision-nav export``) run in ONNX Runtime, the LSTM state and the episode-start flag
are kept between calls.

    from gatevision.pilot import GatePilot
    pilot = GatePilot("pilot.onnx", detector="detector.onnx")  # omitted: the shipped detector (a shipped pilot's own)
    pilot.reset()                                   # a new run
    action = pilot(frame_rgb, imu, depth)           # [v_forward, v_right, v_up, yaw_rate] in [-1, 1]

``GatePilot(..., escape=True)`` adds the escape reflex (``gatevision.reflex``) for a pilot that
reads the detector's box: pinned against something it cannot see (a rope, a post), it backs
off, steps aside and drives past (docs/RESULTS.md, "Session 17"); ``star=True`` the star search: after a
full turn without a confident box (turbid water), legs out and back at the gate's depth.

The IMU is the env's 9 values (linear acceleration m/s^2, angular velocity rad/s, roll/pitch/
yaw in degrees from the start heading; body axes x forward, y left, z up) and depth in m.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gatevision import weights
from gatevision.features.registry import get_feature
from gatevision.reflex import EscapeConfig, ReflexLayer, Reflexes, StarConfig
from gatevision.tinyyolo.runtime import GateDetector

MAP_TAPS = ("basic", "raw")


class PilotPolicy:
    """The exported policy alone, for a batch of already computed inputs (``eval --pilot``)."""

    def __init__(self, path: str | Path, threads: int | None = 1) -> None:
        import onnx
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"pilot {str(self.path)!r} does not exist; write one with gatevision-nav export")
        try:
            proto = onnx.load(str(self.path), load_external_data=False)
        except Exception as exc:
            raise ValueError(f"{str(self.path)!r} is not a readable ONNX model: {exc}") from exc
        self.meta = {p.key: p.value for p in proto.metadata_props}
        if self.meta.get("kind") != "pilot":
            raise ValueError(f"{str(self.path)!r} is not a gatevision pilot (export one with gatevision-nav export)")
        self.inputs: list[str] = json.loads(self.meta["inputs"])
        self.hidden = int(self.meta["lstm_hidden"])
        self.features = self.meta["features"]
        self.config = json.loads(self.meta["config"])
        self.detector_name = weights.shipped_name(self.config.get("detector"))
        """The shipped detector this pilot reads (``shipped:<name>`` in its config: a shipped pilot), else None."""
        if self.detector_name is not None:  # the file in this checkout's weights/ (GatePilot checks it is there)
            if self.detector_name not in weights.SHIPPED:
                raise ValueError(f"pilot {str(self.path)!r} names the shipped detector {self.detector_name!r} in its "
                                 f"metadata, which this checkout does not know (known: {', '.join(weights.SHIPPED)})")
            self.config["detector"] = str(weights.root() / weights.SHIPPED[self.detector_name])
        options = ort.SessionOptions()
        if threads:
            options.intra_op_num_threads = threads
        self.session = ort.InferenceSession(str(self.path), options, providers=["CPUExecutionProvider"])
        self.state: tuple[np.ndarray, np.ndarray] | None = None

    def step(self, obs: dict[str, np.ndarray], episode_start: np.ndarray) -> np.ndarray:
        """One decision for a batch; keeps the (h, c) state between calls."""
        n = len(episode_start)
        if self.state is None or self.state[0].shape[1] != n:
            self.state = (np.zeros((1, n, self.hidden), np.float32), np.zeros((1, n, self.hidden), np.float32))
        feed = {k: np.asarray(obs[k], dtype=np.uint8 if k == "image" else np.float32) for k in self.inputs}
        feed.update(h=self.state[0], c=self.state[1], episode_start=np.asarray(episode_start, np.float32))
        action, h, c = self.session.run(["action", "h_out", "c_out"], feed)
        self.state = (h, c)
        return action


class GatePilot:
    """Detector + exported policy for one vehicle, from a raw camera frame of any size."""

    def __init__(self, pilot: str | Path, detector: str | Path | None = None, threads: int | None = 1,
                 escape: bool | EscapeConfig = False, star: bool | StarConfig = False) -> None:
        self.policy = PilotPolicy(pilot, threads=threads)
        self.spec = get_feature(self.policy.features)
        if (escape or star) and not self.spec.reads_box:
            raise ValueError(f"escape / star: the reflexes read the detector's box, and this pilot's "
                             f"{self.policy.features!r} has none")
        reflexes = Reflexes(escape=(escape if isinstance(escape, EscapeConfig) else EscapeConfig()) if escape else None,
                            star=(star if isinstance(star, StarConfig) else StarConfig()) if star else None)
        self.reflex = ReflexLayer(reflexes) if reflexes.suffix else None
        self.detector = None
        if self.spec.needs_detector:
            if detector is None:  # the shipped detector the pilot names (a -mixed pilot: detector-mixed)
                detector = weights.path(self.policy.detector_name or "detector")
            self.detector = GateDetector(detector, threads=threads)
        self.taps = self.spec.detector_taps
        self.reset()

    def reset(self) -> None:
        """Start a new run: the recurrent state is cleared at the next call."""
        self._start = True
        if self.reflex is not None:
            self.reflex.reset()

    def __call__(self, frame: np.ndarray, imu, depth) -> np.ndarray:
        imu, depth = np.asarray(imu, np.float32), np.asarray(depth, np.float32)
        if imu.size != 9 or depth.size != 1:
            raise ValueError(f"imu must hold 9 values (linear acceleration, angular velocity, rotation: 3 each, as the env observes) "
                             f"and depth 1, got imu of shape {imu.shape} and depth of shape {depth.shape}")
        imu, depth = imu.reshape(1, 9), depth.reshape(1, 1)
        frame_array = np.asarray(frame)
        if frame_array.ndim != 3 or frame_array.shape[2] != 3 or frame_array.dtype != np.uint8:
            raise ValueError(f"frame must be a uint8 (H, W, 3) RGB image, got {frame_array.dtype} {frame_array.shape}")
        if not (np.isfinite(imu).all() and np.isfinite(depth).all()):
            raise ValueError(f"imu and depth must be finite, got imu={imu.tolist()} depth={depth.tolist()}")
        obs = {"imu": imu, "depth": depth}
        if self.detector is not None:
            out = self.detector(frame, outputs=self.taps)
            obs.update({k: v.reshape(1, -1) for k, v in out.items()})
        if "image" in self.policy.inputs:
            size = int(self.policy.meta["image_size"])
            import cv2

            obs["image"] = cv2.resize(frame_array, (size, size), interpolation=cv2.INTER_AREA)[None]
        action = self.policy.step(obs, np.array([self._start]))[0]
        self._start = False
        if self.reflex is not None:
            return self.reflex.override(action, obs["bbox"][0], float(depth[0, 0]), float(imu[0, 8]))
        return action
