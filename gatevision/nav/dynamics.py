"""Simplified AUV dynamics of the paper's simulator (PAPER.md, "What the paper's own
simulator did"): first-order velocity response to thrust set points, level roll and pitch,
no thrust above the surface.

Per linear body axis: m dv/dt = F_max * s - m * k * v, so a held set point s gives
v(t) -> s * F_max / (m k) with time constant 1/k: 50 N / (20 kg * 2 1/s) = 1.25 m/s, 0.5 s.
Yaw likewise, with its own maximum rate and time constant. The update is the exact
solution over one physics step, so it is stable at any step size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class VehicleParams:
    """Defaults: the Unity project of the paper (Table 3 and its TransdecEnvironment)."""

    mass: float = 20.0
    """kg."""
    thrust: float = 50.0
    """N per unit set point on each linear axis."""
    drag: float = 2.0
    """Linear drag, 1/s (time constant 1/drag)."""
    max_yaw_rate: float = 1.0
    """rad/s reached at a held full yaw set point (about 1 rad/s in the paper's simulator)."""
    yaw_drag: float = 2.0
    """Yaw-rate drag, 1/s (0.5 s time constant, as the linear axes)."""
    size: tuple[float, float, float] = (0.24, 0.30, 0.12)
    """Body box length (x, forward), width (y, left), height (z, up), m. The Unity project's
    box is 0.30 x 0.12 x 0.24 m in ITS frame (x right, y up, z forward), i.e. 0.24 m long,
    0.30 m wide and 0.12 m tall."""
    gravity: float = 9.81
    """m/s^2, acts only above the surface (below it the vehicle is neutrally buoyant)."""
    physics_dt: float = 0.02
    """Physics step, s (Unity fixed step)."""

    def __post_init__(self) -> None:
        for name in ("mass", "thrust", "drag", "max_yaw_rate", "yaw_drag", "physics_dt"):
            if not getattr(self, name) > 0:
                raise ValueError(f"VehicleParams.{name} must be > 0, got {getattr(self, name)}")

    @property
    def max_speed(self) -> float:
        """Terminal speed at a full set point on one axis, m/s."""
        return self.thrust / (self.mass * self.drag)


@dataclass
class VehicleState:
    position: np.ndarray
    """World position of the body centre, m (z up, surface at 0)."""
    yaw: float
    """Heading, rad, counter-clockwise from world +x (body x = forward)."""
    velocity: np.ndarray
    """World velocity, m/s."""
    yaw_rate: float
    """rad/s, counter-clockwise positive."""

    def copy(self) -> "VehicleState":
        return VehicleState(self.position.copy(), float(self.yaw), self.velocity.copy(), float(self.yaw_rate))

    @property
    def forward(self) -> np.ndarray:
        return np.array([np.cos(self.yaw), np.sin(self.yaw), 0.0])

    @property
    def left(self) -> np.ndarray:
        return np.array([-np.sin(self.yaw), np.cos(self.yaw), 0.0])

    def to_body(self, v: np.ndarray) -> np.ndarray:
        """World vector -> body frame (x forward, y left, z up)."""
        return np.array([v @ self.forward, v @ self.left, v[2]])


def set_point_velocity(action: np.ndarray, state: VehicleState, params: VehicleParams) -> np.ndarray:
    """World-frame terminal velocity of the set points [v_z forward, v_x right, v_y up, w_y cw]."""
    forward, right, up = float(action[0]), float(action[1]), float(action[2])
    return params.max_speed * (forward * state.forward - right * state.left + np.array([0.0, 0.0, up]))


def step(state: VehicleState, action: np.ndarray, params: VehicleParams,
         current: np.ndarray | None = None) -> VehicleState:
    """Advance one physics step. Above the surface (z > 0) thrust stops and gravity acts.
    ``current``: the water's world velocity (m/s); the drag acts on the velocity relative to
    the water, so the vehicle's velocity tends to its set point plus the current."""
    dt = params.physics_dt
    decay = np.exp(-params.drag * dt)
    new = state.copy()
    if state.position[2] <= 0.0:
        target = set_point_velocity(action, state, params)
        if current is not None:
            target = target + current
        new.velocity = target + (state.velocity - target) * decay
    else:  # out of the water: no thrust, falls back under gravity with the same drag
        new.velocity = state.velocity * decay
        new.velocity[2] -= params.gravity * dt
    yaw_target = -float(action[3]) * params.max_yaw_rate  # w_y = 1 is clockwise = negative ccw yaw rate
    yaw_decay = np.exp(-params.yaw_drag * dt)
    new.yaw_rate = yaw_target + (state.yaw_rate - yaw_target) * yaw_decay
    # exact integral of the exponential approach over the step
    frac = (1.0 - decay) / params.drag
    if state.position[2] <= 0.0:
        new.position = state.position + target * dt + (state.velocity - target) * frac
    else:
        new.position = state.position + 0.5 * (state.velocity + new.velocity) * dt
    yfrac = (1.0 - yaw_decay) / params.yaw_drag
    new.yaw = float(np.arctan2(np.sin(state.yaw + yaw_target * dt + (state.yaw_rate - yaw_target) * yfrac),
                               np.cos(state.yaw + yaw_target * dt + (state.yaw_rate - yaw_target) * yfrac)))
    return new


@dataclass
class Trajectory:
    """States after each of n physics steps under one held action (arrays, row k = step k+1)."""

    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray

    def state(self, k: int) -> VehicleState:
        return VehicleState(self.position[k].copy(), float(self.yaw[k]), self.velocity[k].copy(),
                            float(self.yaw_rate[k]))


def rollout(state: VehicleState, action: np.ndarray, params: VehicleParams, n: int,
            current: np.ndarray | None = None) -> Trajectory:
    """``n`` physics steps of ``step`` in closed form (vectorized), valid while the vehicle
    stays under water: thrust set points are constant over a decision, so velocity and yaw
    rate approach their targets exponentially. The thrust frame turns with the heading; it
    is held at each step's start heading, exactly as ``step`` does."""
    if state.position[2] > 0.0:
        raise ValueError("rollout() is for a submerged vehicle; use step() above the surface")
    dt = params.physics_dt
    k = np.arange(1, n + 1)
    yaw_target = -float(action[3]) * params.max_yaw_rate
    yd = np.exp(-params.yaw_drag * dt)
    yaw_rates = yaw_target + (state.yaw_rate - yaw_target) * yd ** k
    # yaw after k steps: integral of the exponential approach
    yaws_unwrapped = state.yaw + yaw_target * dt * k + (state.yaw_rate - yaw_target) * (1 - yd ** k) / params.yaw_drag
    start_yaws = np.concatenate([[state.yaw], yaws_unwrapped[:-1]])
    forward, right, up = float(action[0]), float(action[1]), float(action[2])
    vmax = params.max_speed
    targets = vmax * np.stack([forward * np.cos(start_yaws) + right * np.sin(start_yaws),
                               forward * np.sin(start_yaws) - right * np.cos(start_yaws),
                               np.full(n, up)], axis=1)
    if current is not None:
        targets = targets + np.asarray(current, dtype=float)
    decay = np.exp(-params.drag * dt)
    frac = (1.0 - decay) / params.drag
    velocity = np.empty((n, 3))
    position = np.empty((n, 3))
    v, p = state.velocity.astype(float), state.position.astype(float)
    for i in range(n):  # a 3-vector recursion: cheap, and exactly step()'s arithmetic
        t = targets[i]
        p = p + t * dt + (v - t) * frac
        v = t + (v - t) * decay
        velocity[i], position[i] = v, p
    yaws = np.arctan2(np.sin(yaws_unwrapped), np.cos(yaws_unwrapped))
    return Trajectory(position, velocity, yaws, yaw_rates)
