"""What a real pool and a real vehicle add to the paper's clean simulator: water currents,
thruster gain errors, latency, actuator noise, IMU bias, dropped camera frames, a gate
turned further off the approach, an obstacle on the way, low light. All off by default
(the paper's simulator); the robustness suite (``nav.robust``) names settings of them.

Everything is drawn per episode from the env's seeded generator, so an episode is fixed by
its seed, as without disturbances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gatevision.sim.water import WaterConfig


@dataclass(frozen=True)
class Disturbances:
    """Per-episode disturbances of ``GateNavEnv`` (``NavEnvConfig.disturb``)."""

    current_speed: tuple[float, float] = (0.0, 0.0)
    """Water current speed drawn per episode, m/s, in a uniformly drawn horizontal
    direction; the vehicle's velocity relative to the water follows its set points, so with
    no command it drifts at the current's speed."""
    current_varying: bool = False
    """The current's direction swings by +-0.5 rad and its speed by +-25% with a period of
    ``current_period_s`` (held over each decision)."""
    current_period_s: float = 30.0
    thruster_gain: float = 0.0
    """Each of the 4 action axes is scaled by a gain drawn from U(1 - x, 1 + x) per episode."""
    latency: tuple[int, int] = (0, 0)
    """Added actuation latency, decisions (each 0.2 s), drawn per episode from [lo, hi]: the
    vehicle executes the action chosen that many decisions earlier (zero before)."""
    action_noise: float = 0.0
    """Gaussian noise added to each executed action component (then clipped), std."""
    imu_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Std of a per-episode bias of the linear acceleration (m/s^2), angular velocity (rad/s)
    and rotation (deg) readings (on top of ``sensor_noise``)."""
    frame_drop: float = 0.0
    """Probability per decision that the camera delivers its previous frame again."""
    gate_yaw_deg: float = 5.0
    """The gate's heading is jittered by U(-x, x) deg about the nominal approach (the paper:
    5); the starts keep the nominal approach, so a larger x turns the gate off the path."""
    obstacle_on_path: bool = False
    """Move the buoy cluster onto the straight line from the start to the gate, half way."""
    light_scale: float = 1.0
    """Multiplies the light intensity (< 1: a dim pool, dusk)."""

    def __post_init__(self) -> None:
        lo, hi = self.current_speed
        if not 0 <= lo <= hi:
            raise ValueError(f"current_speed must be (low, high) with 0 <= low <= high, got {self.current_speed}")
        if not 0 <= self.thruster_gain < 1:
            raise ValueError(f"thruster_gain must lie in [0, 1), got {self.thruster_gain}")
        if not 0 <= self.latency[0] <= self.latency[1]:
            raise ValueError(f"latency must be (low, high) decisions with 0 <= low <= high, got {self.latency}")
        if self.action_noise < 0 or min(self.imu_bias) < 0:
            raise ValueError("action_noise and imu_bias must be >= 0")
        if not 0 <= self.frame_drop < 1:
            raise ValueError(f"frame_drop must lie in [0, 1), got {self.frame_drop}")
        if not 0 <= self.gate_yaw_deg <= 90 or self.current_period_s <= 0 or self.light_scale <= 0:
            raise ValueError("gate_yaw_deg must lie in [0, 90], current_period_s and light_scale must be > 0")


class EpisodeDisturbance:
    """One episode's draw of ``Disturbances`` and its state (latency queue, current phase)."""

    def __init__(self, cfg: Disturbances, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        # nothing is drawn for a disturbance that is off: the episode of a seed stays the same
        self.current_speed, self.current_heading, self.current_phase = 0.0, 0.0, 0.0
        if cfg.current_speed[1] > 0:
            self.current_speed = float(rng.uniform(*cfg.current_speed))
            self.current_heading = float(rng.uniform(-np.pi, np.pi))
            self.current_phase = float(rng.uniform(0, 2 * np.pi))
        self.gain = (rng.uniform(1 - cfg.thruster_gain, 1 + cfg.thruster_gain, 4) if cfg.thruster_gain > 0
                     else np.ones(4))
        delay = int(rng.integers(cfg.latency[0], cfg.latency[1] + 1)) if cfg.latency[1] > 0 else 0
        self.queue = [np.zeros(4)] * delay
        self.imu_bias = np.concatenate([rng.normal(0, s, 3) if s > 0 else np.zeros(3) for s in cfg.imu_bias])

    def current(self, t: float) -> np.ndarray:
        """World-frame water velocity at time ``t`` (s), m/s (horizontal)."""
        if self.current_speed == 0.0:
            return np.zeros(3)
        heading, speed = self.current_heading, self.current_speed
        if self.cfg.current_varying:
            w = 2 * np.pi * t / self.cfg.current_period_s
            heading += 0.5 * np.sin(w + self.current_phase)
            speed *= 1.0 + 0.25 * np.sin(0.7 * w)
        return speed * np.array([np.cos(heading), np.sin(heading), 0.0])

    def executed(self, action: np.ndarray) -> np.ndarray:
        """The action the thrusters carry out for the commanded ``action``."""
        self.queue.append(np.asarray(action, dtype=np.float64))
        a = self.queue.pop(0) * self.gain
        if self.cfg.action_noise > 0:
            a = a + self.rng.normal(0, self.cfg.action_noise, 4)
        return np.clip(a, -1.0, 1.0)

    def drop_frame(self) -> bool:
        return self.cfg.frame_drop > 0 and bool(self.rng.random() < self.cfg.frame_drop)


@dataclass(frozen=True)
class EpisodeVariant:
    """One member of a domain-randomization mixture (``NavEnvConfig.randomize``): what an
    episode drawn from it replaces in the env's config (None: keep the config's)."""

    name: str
    disturb: Disturbances = Disturbances()
    water: WaterConfig | None = None
    start: str | None = None
    sensor_noise: bool = False
