"""The AUV gate-navigation environment (gymnasium)."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, replace

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gatevision.nav import dynamics, rewards
from gatevision.nav.disturb import Disturbances, EpisodeDisturbance, EpisodeVariant
from gatevision.nav.dynamics import VehicleParams, VehicleState
from gatevision.nav.rewards import RewardConfig
from gatevision.sim.camera import CAMERAS, REFERENCE_WIDTH, CameraConfig, camera_aspect, camera_pose, project
from gatevision.sim.gate import GateSpec, gate_preset
from gatevision.sim.geometry import Pose, rot_z
from gatevision.sim.pool import PoolSpec
from gatevision.sim.scene import (PROP_LAYOUT, START_PRESETS, SceneConfig, draw_gate_site, place_props, sample_start,
                                  start_preset)
from gatevision.sim.shapes import bounding_corners
from gatevision.sim.water import WaterConfig, apply_water, sample_water
from gatevision.sim.world import Light, PoolWorld

STARTS = tuple(START_PRESETS)
START_ALIASES = {"paper": "unity"}
"""Legacy names of start presets: ``paper`` was the name of ``unity`` before both of the
paper's readings had a preset (its Unity code's coin flip vs its text's gate out of view)."""
SUCCESS_REGIONS = {"strict": None, "paper": (4.0, 2.5)}
"""Success tests: ``strict`` = the opening shrunk by ``success_margin`` (default, the honest
one); ``paper`` = the Unity project's target rectangle, 4.0 m wide x 2.5 m tall in the gate
plane, centred on the opening (larger than the 3.2 x 1.6 m opening)."""
IMU_ACCELS = ("world", "body-difference")
START_CHOICES = STARTS + tuple(START_ALIASES)
"""What ``--start`` accepts (the presets and their legacy names)."""


def canonical_start(name: str) -> str:
    """The preset a start name means (legacy names mapped); unknown names raise ValueError."""
    name = START_ALIASES.get(name, name)
    if name not in STARTS:
        close = difflib.get_close_matches(name, STARTS, n=1)
        raise ValueError(f"unknown start preset {name!r}; known: {', '.join(STARTS)}"
                         + (f". Did you mean {close[0]}?" if close else ""))
    return name
OUTCOMES = ("success", "missed", "emerged", "timeout")
PRIVILEGED_DIM = 9
"""Size of the ``privileged`` observation: gate coordinates of the vehicle (X, Y, Z; m),
its velocity in the gate frame (m/s), sin and cos of the heading error to the gate normal,
and the yaw rate (rad/s)."""

__all__ = ["GateNavEnv", "NavEnvConfig", "STARTS", "START_CHOICES", "OUTCOMES", "PROP_LAYOUT", "canonical_start"]


@dataclass(frozen=True)
class NavEnvConfig:
    """Arguments of ``GateNavEnv``. Defaults: the paper's (Table 3) and its simulator's."""

    image_size: int | None = 416
    """Camera image side (square, as the paper's 416x416 input); None: no image (fast)."""
    vfov_deg: float = 62.0
    """Camera vertical field of view, deg."""
    camera: str = "square"
    """'square' (a square view at vfov_deg) or 'paper' (the paper's 16:9 sensor at vfov_deg
    vertical, 93.8 deg horizontal, squeezed into the square image: its 1280x720 frames
    rescaled to 416x416, Sec. 3.2); see ``sim.camera.CAMERAS``. A detector trained on the
    other camera's images is refused."""
    oracle: bool = False
    """Add the privileged ``oracle`` key: the true [C, x, y, w, h] of the gate in the image."""
    privileged: bool = False
    """Add the ``privileged`` key: the vehicle's state in the gate frame, for a privileged
    (asymmetric) critic or teacher; never an input of a deployable policy."""
    oracle_max_range: float = 15.0
    """The oracle reports C = 0 beyond this distance to the gate centre, m (murky water hides it)."""
    reward_form: str = "complex"
    """Training reward: position, velocity, noangvel or complex (Eq. 28-32)."""
    start: str = "unity"
    """Start preset: 'unity' (the paper's Unity code: 5.9 m in front, heading along the gate
    normal or turned 90 deg by a coin flip), 'paper-text' (the same place, but a heading from
    which the gate is NOT in view, as the paper's text says), 'hard' (5-15 m, gate out of
    view) or 'far' (5-15 m, heading at the gate +-20 deg). 'paper' is accepted as the legacy
    name of 'unity'."""
    episode_steps: int = 4000
    """L_episode in physics steps (Table 3: 4000 = 80 s)."""
    decision_interval: int = 10
    """Physics steps per decision (Table 3: 10 = 0.2 s)."""
    success_margin: float = 0.10
    """The vehicle's centre must pass the gate plane this far inside the gate's opening, m."""
    success_region: str = "strict"
    """'strict' (the opening shrunk by success_margin) or 'paper' (the Unity project's 4.0 x
    2.5 m target rectangle over the opening): see ``SUCCESS_REGIONS``."""
    miss_half_size: float = 25.0
    """Crossing the gate plane within this half-size (50 x 50 m plane) outside the opening = missed."""
    target_offset: float = 0.0
    """Target point P* along the gate normal from the opening's centre (negative = in front), m."""
    imu_accel: str = "world"
    """How the IMU's linear acceleration is measured: 'world' (the change of the world-frame
    velocity over the decision, in the body frame at its end: what an accelerometer senses,
    including the rotating-frame term v x w when turning) or 'body-difference' (the change of
    the body-frame velocity components: misses that term; the behaviour before this option,
    for controllers trained with it)."""
    sensor_noise: bool = False
    """Gaussian noise on the IMU and depth readings (stds below)."""
    noise_std: tuple[float, float, float, float] = (0.05, 0.01, 0.5, 0.02)
    """Stds of linear acceleration (m/s^2), angular velocity (rad/s), rotation (deg), depth (m)."""
    props: bool = True
    """Place the task props around the gate as obstacles."""
    gate: str = "robosub2018"
    """Gate preset (ignored with gate_mesh)."""
    gate_mesh: str | None = None
    """Mesh file of a custom gate."""
    scene: SceneConfig = field(default_factory=SceneConfig)
    """Gate, prop and start-sampling ranges (``sim.scene``; the start presets' ranges are
    ``sim.scene.START_PRESETS``)."""
    disturb: Disturbances = field(default_factory=Disturbances)
    """Currents, actuation and sensor faults, gate pose, obstacle, light (``nav.disturb``); all
    off by default (the paper's simulator)."""
    randomize: tuple[EpisodeVariant, ...] = ()
    """Domain randomization: each episode draws one of these variants or the config itself
    (uniformly over the 1 + len variants) and runs with its disturbances, water, start and
    sensor noise. Empty (default): no draw, every episode as without the option."""
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    reward: RewardConfig = field(default_factory=RewardConfig)
    water: WaterConfig = field(default_factory=WaterConfig)
    pool: PoolSpec = field(default_factory=PoolSpec)

    def __post_init__(self) -> None:
        if self.image_size is not None and (not isinstance(self.image_size, int) or self.image_size < 16):
            raise ValueError(f"image_size must be None or an integer >= 16, got {self.image_size!r}")
        rewards.check_form(self.reward_form)
        camera_aspect(self.camera)
        object.__setattr__(self, "start", canonical_start(self.start))
        for v in self.randomize:
            if not isinstance(v, EpisodeVariant):
                raise ValueError(f"randomize holds EpisodeVariant entries, got {type(v).__name__}")
            if v.start is not None:
                canonical_start(v.start)
        for name, value, known in (("success_region", self.success_region, tuple(SUCCESS_REGIONS)),
                                   ("imu_accel", self.imu_accel, IMU_ACCELS)):
            if value not in known:
                raise ValueError(f"unknown {name} {value!r}; known: {', '.join(known)}")
        if self.episode_steps < self.decision_interval or self.decision_interval < 1:
            raise ValueError(f"need episode_steps >= decision_interval >= 1, got {self.episode_steps}, "
                             f"{self.decision_interval}")

    def gate_spec(self) -> GateSpec:
        return GateSpec(mesh_path=self.gate_mesh) if self.gate_mesh else gate_preset(self.gate)

    @property
    def max_decisions(self) -> int:
        return self.episode_steps // self.decision_interval


class GateNavEnv(gym.Env):
    """Find the gate with the camera and pass through it (Zielinski & Markowska-Kaczmar 2021).

    ## Action Space
    ``Box(-1, 1, (4,), float32)``: velocity set points [v_z forward, v_x right, v_y up,
    w_y clockwise] (Eq. 8), reached with a first-order lag (0.5 s) by the vehicle's own
    controller: 1.25 m/s per linear axis and 1 rad/s of yaw at full command. Values outside
    [-1, 1] are clipped (documented, not an error); NaN or inf raises ``ValueError``.

    ## Observation Space (Dict)
    | key      | shape         | meaning                                                        |
    |----------|---------------|----------------------------------------------------------------|
    | `image`  | (S, S, 3) u8  | front camera, underwater optics (absent if image_size=None)    |
    | `imu`    | (9,) f32      | linear acceleration (body x fwd, y left, z up; m/s^2), angular |
    |          |               | velocity (rad/s, same axes), rotation (roll, pitch, yaw; deg,  |
    |          |               | relative to the start heading, in (-180, 180])                  |
    | `depth`  | (1,) f32      | depth below the surface, m, >= 0                               |
    | `oracle` | (5,) f32      | (oracle=True) true [C, x, y, w, h] of the gate in the image:   |
    |          |               | C = 1 when its projected box is in view and it is within       |
    |          |               | oracle_max_range, else all 0                                    |
    | `privileged` | (9,) f32  | (privileged=True) gate coordinates (m), gate-frame velocity    |
    |          |               | (m/s), sin/cos of the heading error, yaw rate: for a privileged|
    |          |               | critic or teacher, never for a deployable policy               |
    Linear acceleration (``imu_accel='world'``) is the change of the world-frame velocity over
    the last decision expressed in the body frame at its end, so a steady turn at speed v and
    yaw rate w reads the centripetal v*w towards the turn's centre; the angular acceleration
    (what the paper's simulator emitted) is in ``info``.
    Sign conventions: all IMU axes are the body's (x forward, y left, z up), right-handed, so
    the yaw rate ``imu[5]`` is counter-clockwise positive (seen from above) and the yaw angle
    ``imu[8]`` grows when turning left; the action's w_y is clockwise positive (Eq. 8). A held
    positive w_y therefore reads a NEGATIVE ``imu[5]`` (tends to -w_y rad/s) and a falling
    ``imu[8]``. The privileged key's yaw rate uses the same counter-clockwise sense.

    ## Rewards
    Every decision: the ``reward_form`` (Eq. 28-32; default ``complex``) of the terms of
    Eq. 17-21 in the gate frame (X lateral, Y vertical, Z along the normal), D_exp applied to
    positive values; -1 per decision in contact with the gate, a prop or the pool walls;
    success adds R_success (Eq. 22); missing the gate or surfacing adds -10. ``info`` carries
    every term (``reward_terms``), the evaluation reward of Eq. 33 (``eval_reward``), the
    ``outcome`` and the ``collision`` flag.

    ## Starting State
    ``start='unity'``: quarter A-D at random (mirrored pool), gate jittered +-1 m per axis and
    +-5 deg (its look flipped 180 deg by a coin), the dock 5.9 m in front of the gate plane with
    +-1 m per axis, 0.12-1 m deep, heading along the gate normal or turned 90 deg (coin flip),
    props +-1 m, +-5 deg. ``start='paper-text'``: the same place and depth, but a heading drawn
    uniformly from which the gate is NOT in the camera's view (checked, redrawn): the paper's
    text (Sec. 4.1) says the gate is out of view at the start. ``start='hard'``: 5-15 m in front, up to 5 m to the side, 0.12-2 m
    deep, and a heading from which the gate is NOT in the camera's view (checked, redrawn).
    ``start='far'``: 5-15 m in front, up to 2 m to the side, 0.12-2 m deep, heading at the
    gate's centre +-20 deg (the robustness suite's far gate, with ``disturb.gate_yaw_deg``).
    Water, light and camera effects are drawn per episode as in the dataset generator.

    ``reset(options={"start": (X, Y, Z, heading_deg)})`` starts at a chosen point in gate
    coordinates instead (X right, Y up, Z along the normal; heading relative to the normal).

    ## Episode End
    Terminated: ``success`` when the vehicle's centre crosses the gate plane inside the opening
    shrunk by ``success_margin`` (``success_region='paper'``: inside the Unity project's 4.0 x
    2.5 m target rectangle instead); ``missed`` when it crosses the plane elsewhere (within the
    50 x 50 m plane); ``emerged`` when the top of the vehicle breaks the surface. Truncated
    (``timeout``) after ``episode_steps`` physics steps (4000 = 400 decisions).

    ## Arguments
    ``GateNavEnv(config=NavEnvConfig(...), render_mode=None | "rgb_array")`` or keyword
    overrides of NavEnvConfig's fields: ``gymnasium.make("gatevision/GateNav-v0", image_size=None,
    oracle=True)``. ``render()`` gives a top view with the path and the camera view inset.

    ## Version History
    - v0: first version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, config: NavEnvConfig | None = None, render_mode: str | None = None, **overrides) -> None:
        super().__init__()
        if config is None:
            config = NavEnvConfig(**overrides)
        elif overrides:
            config = replace(config, **overrides)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.vehicle = config.vehicle
        self.camera = CameraConfig(width=config.image_size or 128, height=config.image_size or 128,
                                   vfov_deg=config.vfov_deg, sensor_aspect=CAMERAS[config.camera])
        self.world = PoolWorld(pool=config.pool, gate=config.gate_spec(),
                               props=config.scene.props.names if config.props else (), collisions=True)
        self.start_preset = start_preset(config.start)
        self.variant, self.episode = "nominal", config
        self._gate_local = bounding_corners(self.world.gate_parts)
        width, height = config.gate_spec().opening
        self.opening = (width, height)
        self._vehicle_probe = self.world.box_probe(config.vehicle.size)
        self._obstacles = np.asarray(self.world.obstacles())
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = self.observation_space_for(config)
        self.state: VehicleState | None = None
        self._closed = False

    @staticmethod
    def observation_space_for(config: NavEnvConfig) -> spaces.Dict:
        """The observation space of an env built with ``config`` (no world is built)."""
        imu_bound = np.array([100.0] * 3 + [20.0] * 3 + [180.0] * 3, dtype=np.float32)
        obs = {"imu": spaces.Box(-imu_bound, imu_bound, dtype=np.float32),
               "depth": spaces.Box(0.0, float(config.pool.deep_depth + 1.0), shape=(1,), dtype=np.float32)}
        if config.image_size:
            obs["image"] = spaces.Box(0, 255, shape=(config.image_size, config.image_size, 3), dtype=np.uint8)
        if config.oracle:
            obs["oracle"] = spaces.Box(0.0, 1.0, shape=(5,), dtype=np.float32)
        if config.privileged:
            obs["privileged"] = spaces.Box(-np.inf, np.inf, shape=(PRIVILEGED_DIM,), dtype=np.float32)
        return spaces.Dict(obs)

    # -- episode set-up ----------------------------------------------------

    def _episode_config(self) -> tuple[str, NavEnvConfig]:
        """(name, config) of the next episode: with ``randomize``, one variant drawn (or none)."""
        cfg = self.config
        if not cfg.randomize:
            return "nominal", cfg
        k = int(self.np_random.integers(len(cfg.randomize) + 1))
        if k == 0:
            return "nominal", cfg
        v = cfg.randomize[k - 1]
        over = {"disturb": v.disturb, "sensor_noise": v.sensor_noise or cfg.sensor_noise, "randomize": ()}
        if v.water is not None:
            over["water"] = v.water
        if v.start is not None:
            over["start"] = v.start
        return v.name, replace(cfg, **over)

    def _place_scene(self) -> None:
        rng, cfg = self.np_random, self.episode
        site = draw_gate_site(rng, cfg.pool, cfg.scene.gate)
        self.quarter = site.quarter
        centre = site.centre.copy()
        centre[2] = min(centre[2], -(self.opening[1] / 2 + cfg.scene.gate_top_clearance))
        self.approach_yaw = site.yaw
        self.start_yaw_ref = self.approach_yaw  # the starts' approach line
        if cfg.disturb.gate_yaw_deg != 5.0:  # the gate turned off the approach line
            self.approach_yaw = float(site.site_yaw + np.radians(rng.uniform(-1, 1) * cfg.disturb.gate_yaw_deg))
        self.gate_centre = centre
        self.gate_pose = Pose.from_yaw(centre, self.approach_yaw + (np.pi if site.flipped else 0.0))
        self.world.set_gate(self.gate_pose)
        self.gate_frame = rot_z(self.approach_yaw)  # columns: along (normal), left, up
        self.gate_corners = self.gate_pose.transform(self._gate_local)
        poses = place_props(rng, centre, self.approach_yaw, cfg.pool, cfg.scene.props) if cfg.props else {}
        self.world.set_props(poses)
        self._prop_poses = poses
        self._cache_obstacles()
        self.target = centre + self.gate_frame[:, 0] * cfg.target_offset

    def _start_state(self) -> VehicleState:
        preset = start_preset(self.episode.start)
        sx, sy = self.config.pool.quarter_signs(self.quarter)

        def accept(pos: np.ndarray, yaw: float) -> bool:
            if self._contact(pos, yaw) or not self._in_pool(pos):
                return False
            state = VehicleState(pos, yaw, np.zeros(3), 0.0)
            return not (preset.gate_out_of_view and self._gate_box(state)[0] > 0)

        pos, yaw = sample_start(self.np_random, self.gate_centre, self.start_yaw_ref, preset, turn_sign=sx * sy,
                                accept=accept, max_tries=self.config.scene.start_tries)
        return VehicleState(pos, yaw, np.zeros(3), 0.0)

    def _state_from_gate_coords(self, start) -> VehicleState:
        """``options={"start": (X, Y, Z, heading_deg)}``: a start in gate coordinates (X right,
        Y up, Z along the normal from the opening's centre) with a heading relative to the
        gate's normal (0 = facing through the gate, positive = turned left)."""
        try:
            x, y, z, heading = (float(v) for v in start)
        except (TypeError, ValueError):
            raise ValueError(f"options['start'] must be (X, Y, Z, heading_deg), got {start!r}") from None
        f = self.gate_frame
        pos = self.gate_centre - f[:, 1] * x + f[:, 2] * y + f[:, 0] * z
        if not self._in_pool(pos) or pos[2] > 0:
            raise ValueError(f"options['start'] {start!r} puts the vehicle outside the water")
        return VehicleState(pos, float(self.approach_yaw + np.radians(heading)), np.zeros(3), 0.0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self._closed:
            raise RuntimeError("reset() on a closed GateNavEnv")
        self.variant, self.episode = self._episode_config()
        self._place_scene()
        if options and "start" in options:
            self.state = self._state_from_gate_coords(options["start"])
        else:
            self.state = self._start_state()
        self.start_yaw = self.state.yaw
        self.water = sample_water(self.np_random, self.episode.water, depth=2.0)
        dist = self.episode.disturb
        if dist.light_scale != 1.0:
            self.water = replace(self.water, light_intensity=self.water.light_intensity * dist.light_scale)
        self.light = Light(direction=self.water.light_direction, ambient=0.5 * self.water.light_intensity,
                           diffuse=0.4 * self.water.light_intensity)
        if dist.obstacle_on_path:
            self._obstacle_on_path()
        self.disturbance = EpisodeDisturbance(dist, self.np_random)
        self.steps = 0
        self.path = [self.state.position.copy()]
        self.path_length = 0.0
        self.prev_body_velocity = np.zeros(3)
        self.prev_yaw_rate = 0.0
        self.along_prev = self._gate_coords(self.state.position)[2]
        self.last_image: np.ndarray | None = None
        obs = self._observe(np.zeros(3), 0.0)
        info = self._info(None, False, None, 0.0)
        info["target_distance"] = float(np.linalg.norm(self.target - self.state.position))  # for SPL
        info["variant"] = self.variant  # the randomize variant of this episode ('nominal' without)
        return obs, info

    def _obstacle_on_path(self) -> None:
        """The buoy cluster half way along the straight line from the start to the gate."""
        if "buoys" not in self._prop_poses:
            raise ValueError("obstacle_on_path needs the props (props=True)")
        mid = 0.5 * (self.state.position + self.gate_centre)
        mid[:2] += self.np_random.uniform(-0.3, 0.3, 2)
        self._prop_poses["buoys"] = Pose.from_yaw(mid, self.approach_yaw)
        self.world.set_props(self._prop_poses)
        self._cache_obstacles()

    # -- geometry -----------------------------------------------------------

    def to_gate_frame(self, v: np.ndarray) -> np.ndarray:
        """World vector -> the gate's axes (X lateral, right; Y vertical; Z along the normal)."""
        local = self.gate_frame.T @ np.asarray(v)
        return np.array([-local[1], local[2], local[0]])

    def _gate_coords(self, p: np.ndarray) -> np.ndarray:
        """World point -> gate coordinates (to_gate_frame) from the gate centre."""
        return self.to_gate_frame(np.asarray(p) - self.gate_centre)

    def _in_pool(self, p: np.ndarray) -> bool:
        pool = self.config.pool
        r = max(self.vehicle.size) / 2
        floor = -pool.water_depth_at(p[0], p[1])
        return abs(p[0]) <= pool.length / 2 - r and abs(p[1]) <= pool.width / 2 - r and p[2] >= floor + r

    def _cache_obstacles(self) -> None:
        """Centres and bounding radii of the (static) gate and props, for a cheap prefilter."""
        self._obstacle_centres, self._obstacle_radii = self.world.obstacle_spheres()

    def _contact(self, p: np.ndarray, yaw: float) -> bool:
        near = np.linalg.norm(self._obstacle_centres - p, axis=1) <= self._obstacle_radii + max(self.vehicle.size)
        return self.world.touches(self._vehicle_probe, Pose.from_yaw(p, yaw), self._obstacles[near])

    def _camera(self, state: VehicleState) -> Pose:
        return camera_pose(Pose.from_yaw(state.position, state.yaw), self.camera)

    def _gate_box(self, state: VehicleState) -> np.ndarray:
        """True [C, x, y, w, h] of the gate in the camera image, by projection."""
        cam = self._camera(state)
        if np.linalg.norm(self.gate_centre - cam.position) > self.config.oracle_max_range:
            return np.zeros(5, dtype=np.float32)
        uv, in_front = project(self.gate_corners, cam, self.camera)
        if not in_front.all():
            return np.zeros(5, dtype=np.float32)
        x0, y0 = np.clip(uv.min(axis=0), 0, 1)
        x1, y1 = np.clip(uv.max(axis=0), 0, 1)
        if x1 - x0 <= 1e-3 or y1 - y0 <= 1e-3:
            return np.zeros(5, dtype=np.float32)
        return np.array([1.0, (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0], dtype=np.float32)

    # -- stepping -----------------------------------------------------------

    def step(self, action):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (4,):
            raise ValueError(f"action must have 4 values [v_z, v_x, v_y, w_y], got shape {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a.tolist()}")
        a = self.disturbance.executed(np.clip(a, -1.0, 1.0))
        cfg = self.config
        self._current = self.disturbance.current(self.steps * self.vehicle.physics_dt)
        start_world_vel = self.state.velocity.copy()
        start_vel = self.state.to_body(start_world_vel)
        start_rate = self.state.yaw_rate
        collided, outcome = self._advance(a, cfg.decision_interval)
        self.path.append(self.state.position.copy())
        dt = cfg.decision_interval * self.vehicle.physics_dt
        body_vel = self.state.to_body(self.state.velocity)
        if cfg.imu_accel == "world":
            accel = self.state.to_body(self.state.velocity - start_world_vel) / dt
        else:
            accel = (body_vel - start_vel) / dt
        ang_accel = (self.state.yaw_rate - start_rate) / dt
        terms = self._terms()
        reward = rewards.form_reward(cfg.reward_form, terms, cfg.reward)
        if collided:
            reward += cfg.reward.collision
        if outcome == "success":
            reward += rewards.success_reward(terms, cfg.reward)
        elif outcome in ("missed", "emerged"):
            reward += cfg.reward.fatal
        terminated = outcome is not None
        truncated = not terminated and self.steps >= cfg.episode_steps
        if truncated:
            outcome = "timeout"
        obs = self._observe(accel, ang_accel)
        info = self._info(outcome, collided, terms, reward)
        info["angular_acceleration"] = np.array([0.0, 0.0, ang_accel], dtype=np.float32)
        return obs, float(reward), terminated, truncated, info

    def _advance(self, a: np.ndarray, n: int) -> tuple[bool, str | None]:
        """Advance ``n`` physics steps under action ``a``; returns (collided, outcome).

        Far from obstacles and under water the whole decision is one closed-form rollout
        and the gate-plane crossing is found on its sub-step positions; near an obstacle,
        near a wall or at the surface it goes step by step with collide-and-slide."""
        traj = None
        if self.state.position[2] <= 0.0:
            traj = dynamics.rollout(self.state, a, self.vehicle, n, current=self._current)
            top = traj.position[:, 2].max() + self.vehicle.size[2] / 2
            if top > 0.0 or self._near_obstacle(traj.position) or not all(self._in_pool(p) for p in traj.position):
                traj = None
        if traj is None:
            collided, outcome = False, None
            for _ in range(n):
                new, hit = self._resolve(self.state, dynamics.step(self.state, a, self.vehicle, current=self._current))
                collided |= hit
                self._move_to(new)
                outcome = self._crossing(self.state.position)
                if outcome is None and self.state.position[2] + self.vehicle.size[2] / 2 > 0.0:
                    outcome = "emerged"
                if outcome:
                    break
            return collided, outcome
        pts = traj.position
        along = np.array([self._gate_coords(p)[2] for p in pts])
        prev = np.concatenate([[self.along_prev], along[:-1]])
        cross = np.flatnonzero((prev < 0.0) & (along >= 0.0))
        if cross.size:
            k = int(cross[0])
            self._move_to(traj.state(k), steps=k + 1, path_points=pts[:k + 1])
            return False, self._crossing(self.state.position)
        self._move_to(traj.state(n - 1), steps=n, path_points=pts)
        self.along_prev = along[-1]
        return False, None

    def _free(self, p: np.ndarray, yaw: float) -> bool:
        return self._in_pool(p) and not self._contact(p, yaw)

    def _resolve(self, old: VehicleState, new: VehicleState) -> tuple[VehicleState, bool]:
        """Collide and slide: a blocked step keeps the first of its axis-wise parts that is
        free (horizontal, vertical, then each horizontal axis) and loses the velocity along
        the blocked axes, so a vehicle pressed against a bar can still slide along it."""
        if self._free(new.position, new.yaw):
            return new, False
        if not self._free(old.position, new.yaw):
            new.yaw = old.yaw  # turning into an obstacle is blocked too
        delta = new.position - old.position
        for mask in ((1.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)):
            m = np.asarray(mask)
            candidate = old.position + delta * m
            if np.any(m * delta) and self._free(candidate, new.yaw):
                new.position = candidate
                new.velocity = new.velocity * m
                return new, True
        new.position = old.position.copy()
        new.velocity = np.zeros(3)
        return new, True

    def _move_to(self, new: VehicleState, steps: int = 1, path_points: np.ndarray | None = None) -> None:
        pts = np.vstack([self.state.position, path_points if path_points is not None else new.position])
        self.path_length += float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        self.state = new
        self.steps += steps

    def _near_obstacle(self, pts: np.ndarray) -> bool:
        d = np.linalg.norm(pts[:, None, :] - self._obstacle_centres[None], axis=2)
        return bool((d <= self._obstacle_radii[None] + max(self.vehicle.size)).any())

    def _crossing(self, position: np.ndarray) -> str | None:
        x, y, z = self._gate_coords(position)
        crossed = self.along_prev < 0.0 <= z
        self.along_prev = z
        if not crossed:
            return None
        region = SUCCESS_REGIONS[self.config.success_region]
        if region is None:
            w, h = self.opening
            w, h = w - 2 * self.config.success_margin, h - 2 * self.config.success_margin
        else:
            w, h = region
        if abs(x) <= w / 2 and abs(y) <= h / 2:
            return "success"
        if abs(x) <= self.config.miss_half_size and abs(y) <= self.config.miss_half_size:
            return "missed"
        return None

    def _terms(self) -> rewards.RewardTerms:
        s = self.state
        offset = self._gate_coords(s.position) - self._gate_coords(self.target)
        dgamma = rewards.wrap_angle(self.approach_yaw - s.yaw)
        return rewards.compute_terms(offset=offset, dgamma=dgamma, velocity=self.to_gate_frame(s.velocity),
                                     to_target=self.to_gate_frame(self.target - s.position), yaw_rate_norm=s.yaw_rate / self.vehicle.max_yaw_rate,
                                     step=self.steps, episode_steps=self.config.episode_steps,
                                     v_max=self.vehicle.max_speed, cfg=self.config.reward)

    def _observe(self, accel: np.ndarray, ang_accel: float) -> dict:
        cfg, s = self.config, self.state
        yaw_rel = float(np.degrees(rewards.wrap_angle(s.yaw - self.start_yaw)))
        if yaw_rel == -180.0:
            yaw_rel = 180.0
        imu = np.array([*accel, 0.0, 0.0, s.yaw_rate, 0.0, 0.0, yaw_rel], dtype=np.float64)
        depth = np.array([max(0.0, -s.position[2])])
        if self.episode.sensor_noise:
            sa, sw, sr, sd = cfg.noise_std
            imu[:3] += self.np_random.normal(0, sa, 3)
            imu[3:6] += self.np_random.normal(0, sw, 3)
            imu[6:] += self.np_random.normal(0, sr, 3)
            depth = np.maximum(depth + self.np_random.normal(0, sd, 1), 0.0)
        imu += self.disturbance.imu_bias
        obs = {"imu": imu.astype(np.float32), "depth": depth.astype(np.float32)}
        if cfg.image_size:
            dropped = self.last_image is not None and self.disturbance.drop_frame()
            obs["image"] = self.last_image if dropped else self._render_camera()
        if cfg.oracle:
            obs["oracle"] = self._gate_box(s)
        if cfg.privileged:
            dgamma = rewards.wrap_angle(self.approach_yaw - s.yaw)
            obs["privileged"] = np.array([*self._gate_coords(s.position), *self.to_gate_frame(s.velocity),
                                          np.sin(dgamma), np.cos(dgamma), s.yaw_rate], dtype=np.float32)
        return obs

    def _render_camera(self) -> np.ndarray:
        frame = self.world.render(self._camera(self.state), self.camera, self.light)
        self.last_image = apply_water(frame.rgb, frame.range, self.water, self.np_random,
                                      scale=self.camera.width / REFERENCE_WIDTH)
        return self.last_image

    def _info(self, outcome, collided: bool, terms, reward: float) -> dict:
        s = self.state
        info = {"outcome": outcome, "collision": bool(collided), "step": self.steps,
                "pose": np.array([*s.position, np.degrees(s.yaw)], dtype=np.float32),
                "gate_coords": self._gate_coords(s.position).astype(np.float32),
                "velocity": s.velocity.astype(np.float32),
                "gate_velocity": self.to_gate_frame(s.velocity).astype(np.float32), "path_length": float(self.path_length),
                "quarter": self.quarter}
        if outcome is not None:
            info["is_success"] = outcome == "success"  # read by SB3's callbacks and RL Zoo
        if terms is not None:
            info["reward_terms"] = terms.as_dict()
            info["eval_reward"] = rewards.eval_reward(terms)
            info["reward"] = float(reward)
        return info

    # -- rendering ------------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from gatevision.nav.render import top_view

        inset = self.last_image if self.last_image is not None else None
        if inset is None:
            frame = self.world.render(self._camera(self.state), CameraConfig(width=160, height=160), self.light)
            inset = apply_water(frame.rgb, frame.range, self.water, np.random.default_rng(0),
                                scale=160 / REFERENCE_WIDTH)
        return top_view(self, inset)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.world.close()
        super().close()
