"""A hand-written visual-servo controller on the gate's bounding box: the classical
reference the learned policies must beat.

Behaviour, from a box [C, x, y, w, h] (oracle or detector) and the depth sensor:
- search: no confident box -> turn on the spot (towards the side the gate was last seen)
  while holding a search depth; with ``search='sweep'`` (and the IMU's yaw angle given), a
  full turn without a confident box is followed by a run forward along the heading where the
  box's confidence peaked (even below the threshold: a far gate reads 0.2-0.3), or straight
  on when nothing showed, then another turn;
- centre and approach: yaw rate and vertical set points proportional to the box's offset
  from the image centre; forward speed falls as the box grows;
- commit: once the box is wide and centred, drive straight ahead (heading and depth held)
  for a fixed time, so it passes through although the gate leaves the view up close;
- escape (``escape=True``): a box that stops moving while the servo drives at it means the
  vehicle is blocked (a buoy's rope or a post on the line to the gate): back off, step
  sideways, drive on, then approach again.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from gatevision.sim.camera import camera_aspect
from gatevision.reflex import Escape, EscapeConfig, StarConfig, StarSearch, wrap_deg as _wrap


SEARCHES = ("spin", "sweep", "star")
"""The servo's search behaviours (``ServoConfig.search``)."""

SERVO_TEACHERS = ("servo", "servo-detector", "servo-gated")
"""The hand-written teachers. ``servo`` reads the oracle box: it sees the gate wherever the
oracle does (up to ``oracle_max_range``), also where the detector does not, and its search
turns towards the side the *oracle* last saw the gate. Measured on session 3's basic-bb run
(``runs/exp/servo_basicbb_scaled``, ``scripts/dagger_label_gap.py``): in rounds 0-4 (loss
0.004-0.034) the teacher searches in 20-26% of the decisions and always turns to the side the
detector last saw the gate; once the students fail (rounds 5-9) the searches fill 40-71% of
the new data, in round 6 (loss 0.071) the teacher's turn agrees with the detector's last side
in only 18% of them (a median 137 decisions after the detector last saw the gate), and in
rounds 7-9 it agrees (93-96%) but 59-71% of the search decisions lie further back than the
32-decision BPTT window. ``servo-detector`` (``nav.distill.Teacher``) reads the real detector's box instead (one more
detector call per decision): its every label is a function of what the student saw. Measured
worse (one seed, docs/RESULTS.md): the detector box's frame-to-frame jitter, through the servo's
switches, makes its labels noisier (loss 0.028 vs 0.005 after round 2; round 2's student
alone passed 8 of 40 vs 35-40 of 40), so ``servo`` stays the default. ``servo-gated``
(``nav.distill.DetectionGate``) takes the oracle box's geometry (no jitter) but only while
the real detector has seen the gate (confidence >= the servo's threshold) within the last
``GATE_MEMORY`` decisions; otherwise the teacher searches: it never acts on a gate that the
student's detector has not shown it."""

GATE_MEMORY = 3
"""Decisions a detection keeps the ``servo-gated`` teacher approaching (0.6 s)."""


@dataclass(frozen=True)
class ServoConfig:
    threshold: float = 0.5
    """Box confidence above which the gate counts as seen."""
    search_yaw: float = 0.5
    """Yaw set point while searching (positive = clockwise)."""
    search_depth: float = 1.8
    """Depth held while searching, m."""
    k_yaw: float = 2.0
    """Yaw set point per unit horizontal offset of the box centre (image widths of the square
    camera: the offset is scaled by ``view_scale`` first)."""
    k_vertical: float = 2.5
    """Vertical set point per unit vertical offset of the box centre (image heights)."""
    approach_speed: float = 0.8
    """Forward set point while the box is small."""
    min_speed: float = 0.3
    """Forward set point when the box nearly fills the view."""
    commit_width: float = 0.7
    """Box width (image fraction, scaled by ``view_scale``) at which the controller commits to pass through."""
    commit_centre: float = 0.15
    """Largest offset of the box centre from the image centre to commit (horizontally after
    ``view_scale``; vertically as it is: the squeezed camera keeps its vertical view)."""
    commit_decisions: int = 25
    """Decisions driven straight after committing (25 x 0.2 s = 5 s, about 6 m)."""
    search: str = "spin"
    """'spin': turn on the spot until the gate shows (the classical baseline); 'sweep': after
    each full turn without a confident box, drive ``sweep_decisions`` along the heading of the
    turn's highest box confidence (if it reached ``cue_confidence``; else straight on), then
    turn again; 'star': after a full turn without a confident box, drive the ``star_legs`` out
    and back from where the turn ended, then turn again (a search for water too turbid to see
    the gate from the start). 'sweep' and 'star' need the IMU's yaw angle (``imu[8]``); without
    it they spin."""
    sweep_decisions: int = 20
    """Decisions driven forward between two search turns (20 x 0.2 s = 4 s, about 4.5 m)."""
    cue_confidence: float = 0.1
    """Lowest peak confidence of a turn that is followed as the gate's bearing."""
    sweep_speed: float = 1.0
    """Forward set point of the run between two search turns (and of the star's legs)."""
    star_legs: tuple[float, ...] = (0.0, 90.0, -90.0, 180.0)
    """'star': headings of the legs, degrees counter-clockwise from the start heading (the zero
    of ``imu[8]``), each driven ``leg_decisions`` out and as many back from where the first
    full turn without a confident box ended; a turn's peak confidence >= ``cue_confidence``
    puts its heading first (and drops the legs within 45 deg of it). The order suits a robot
    put in the water facing the gate or square to it (the ``unity`` start's coin flip)."""
    leg_decisions: int = 30
    """Decisions driven out (and back) on each star leg (30 x 0.2 s = 6 s, about 7 m at full
    set point: past a gate 5.9 +- 1 m away)."""
    leg_depth: float = 2.7
    """Depth held on the star's legs, m: the pool's gate depth (``PoolSpec.gate_depth``), so a
    leg that meets an unseen gate crosses the plane at the opening's nominal height."""
    view_scale: float = 1.0
    """The image-plane settings above (``k_yaw``, ``commit_width``, ``commit_centre``) were set on
    the square 62-deg camera. On a wider view one image width spans more bearing: the servo
    multiplies the box's horizontal offset from the image centre and its width by this before
    reading them, so a gate at a given bearing and range reads as it would on the square
    camera. A view squeezed horizontally by the sensor's aspect a (the paper's 16:9 sensor in a
    square image, Sec. 3) has tan(hfov / 2) = a tan(vfov / 2), so the scale is a: 16/9 for
    ``camera='paper'`` (:func:`for_camera`); 1 for the square camera. The escape reflex's
    stall test reads the raw box (``reflex.EscapeConfig.stall_tolerance``), i.e. 16/9 looser in
    bearing horizontally on the paper camera."""
    escape: bool = False
    """Step around what blocks the approach (``gatevision.reflex.Escape``, configured by
    ``reflex``): the servo cannot see an obstacle, but it sees the image stop changing (the
    box still while it approaches or commits) or its search turn stop turning. Designed
    on the suite's ``obstacle`` cell, where what blocks the servo is the buoy cluster's anchor
    rope at the height it flies (docs/RESULTS.md, session 17)."""
    reflex: EscapeConfig = field(default_factory=EscapeConfig)
    """The escape reflex's stall rule and manoeuvre (used with ``escape=True``)."""

    def __post_init__(self) -> None:
        if self.search not in SEARCHES:
            raise ValueError(f"ServoConfig.search must be one of {SEARCHES}, got {self.search!r}")
        if not isinstance(self.reflex, EscapeConfig):
            raise TypeError(f"ServoConfig.reflex must be an EscapeConfig, got {type(self.reflex).__name__}")
        for name in ("sweep_decisions", "commit_decisions", "leg_decisions"):
            if getattr(self, name) < 1:
                raise ValueError(f"ServoConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not self.star_legs or not all(np.isfinite(h) for h in self.star_legs):
            raise ValueError(f"ServoConfig.star_legs must be finite headings in degrees, got {self.star_legs!r}")
        if not self.leg_depth > 0:
            raise ValueError(f"ServoConfig.leg_depth must be > 0 m (below the surface), got {self.leg_depth}")
        if not (np.isfinite(self.view_scale) and 0.1 <= self.view_scale <= 10.0):
            raise ValueError(f"ServoConfig.view_scale must be in [0.1, 10], got {self.view_scale}")


def for_camera(config: ServoConfig, camera: str | None) -> ServoConfig:
    """``config`` for the env's named camera (``sim.camera.CAMERAS``): its ``view_scale`` is the
    sensor's aspect where the view is squeezed into the square image (16/9 for 'paper'), else 1."""
    aspect = camera_aspect(camera or "square")
    return replace(config, view_scale=1.0 if aspect is None else float(aspect))


SERVO_POLICIES = {"servo": ServoConfig(), "servo-sweep": ServoConfig(search="sweep"),
                  "servo-star": ServoConfig(search="star"), "servo-escape": ServoConfig(escape=True)}
"""The servo baselines by name (``gatevision-nav eval --policy``, the robustness suite's
``--controllers``): ``servo`` spins on the spot while it searches (the classical baseline the
docs/RESULTS.md's servo rows use), ``servo-sweep`` runs forward between turns (``search='sweep'``),
``servo-star`` drives out-and-back legs from its start after a blind turn (``search='star'``:
turbid water, where the gate is invisible from the start), ``servo-escape`` spins and steps
around what blocks its approach (``escape=True``)."""


class VisualServo:
    """``servo(bbox, depth) -> action`` with internal mode; ``reset()`` between episodes."""

    def __init__(self, config: ServoConfig | None = None) -> None:
        self.config = c = config or ServoConfig()
        self.star_config = None  # only the star search drives legs (its settings are validated then)
        if c.search == "star":
            self.star_config = StarConfig(threshold=c.threshold, legs=c.star_legs, leg_decisions=c.leg_decisions,
                                          leg_depth=c.leg_depth, speed=c.sweep_speed, cue_confidence=c.cue_confidence)
        self.reset()

    def reset(self) -> None:
        self.last_side = 1.0
        self.commit_left = 0
        self._new_turn(None)
        self.reflex = Escape(self.config.reflex)

    def _new_turn(self, yaw: float | None) -> None:
        """Start a search turn at heading ``yaw`` (deg): nothing turned, no peak yet."""
        self.turned, self.prev_yaw = 0.0, yaw
        self.peak_conf, self.peak_yaw = 0.0, None
        self.run_left, self.run_yaw = 0, None
        self.star = StarSearch(self.star_config)  # the star's legs (search='star')

    def _leg(self, depth: float, yaw: float) -> np.ndarray:
        """One decision of the star's current segment (``reflex.StarSearch.leg``); after the
        last one the servo turns again where it ended."""
        action = self.star.leg(depth, yaw)
        if not self.star.active:
            self._new_turn(yaw)
        return action

    def _search(self, conf: float, depth: float, yaw: float | None) -> np.ndarray:
        c = self.config
        vertical = float(np.clip(2.0 * (depth - c.search_depth), -1, 1))  # too deep -> go up
        spin = np.array([0.0, 0.0, vertical, c.search_yaw * self.last_side], dtype=np.float32)
        if c.search == "spin" or yaw is None:
            return spin
        if self.star.active:
            return self._leg(depth, yaw)
        if self.run_left > 0:  # the run between two turns: hold the chosen heading
            self.run_left -= 1
            if self.run_left == 0:
                self._new_turn(yaw)
            err = 0.0 if self.run_yaw is None else _wrap(yaw - self.run_yaw)
            # imu[8] grows turning left (ccw) and the action's yaw is clockwise positive
            return np.array([c.sweep_speed, 0.0, vertical, float(np.clip(err / 30.0, -1, 1))], dtype=np.float32)
        if self.prev_yaw is not None:
            self.turned += abs(_wrap(yaw - self.prev_yaw))
        self.prev_yaw = yaw
        if conf > self.peak_conf:
            self.peak_conf, self.peak_yaw = conf, yaw
        if self.turned < 360.0:
            return spin
        target = self.peak_yaw if self.peak_conf >= c.cue_confidence else None
        if c.search == "star":
            self.star.plan(target)
            return self._leg(depth, yaw)
        self.run_left, self.run_yaw = c.sweep_decisions, target
        return self._search(conf, depth, yaw)

    def __call__(self, bbox: np.ndarray, depth: float, yaw: float | None = None,
                 cue: np.ndarray | None = None) -> np.ndarray:
        """Action for a box [C, x, y, w, h], the depth (m) and, for ``search='sweep'``, the
        IMU's yaw angle in degrees (``imu[8]``, counter-clockwise positive). ``cue``: the box
        whose stillness means blocked (``escape``), whatever its confidence: the detector's raw
        box where ``bbox`` is a gated or oracle one (default: ``bbox``)."""
        c = self.config
        conf, x, y, w, h = (float(v) for v in bbox)
        if not np.isfinite(conf) or not np.isfinite(depth):
            raise ValueError(f"servo input must be finite: box confidence {conf}, depth {depth}")
        cue = np.asarray(bbox if cue is None else cue, dtype=np.float64)
        if c.escape and not np.all(np.isfinite(cue)):
            raise ValueError(f"servo cue box must be finite, got {cue}")
        if self.reflex.active:
            return self.reflex.step()
        if self.commit_left > 0:
            self.commit_left -= 1
            if c.escape:
                self.reflex.reset_spin()
                if self.reflex.stalled(cue, True):
                    self.commit_left = 0
                    return self.reflex.start()
            return np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)
        if conf < c.threshold:
            action = self._search(conf, depth, None if yaw is None else float(yaw))
            if c.escape:
                self.reflex.reset_stall()
                if yaw is not None and self.reflex.spin_blocked(float(yaw), action):
                    return self.reflex.start()
            return action
        self._new_turn(None if yaw is None else float(yaw))
        dx, dy, w = (x - 0.5) * c.view_scale, y - 0.5, w * c.view_scale  # in the square camera's terms
        self.last_side = 1.0 if dx >= 0 else -1.0
        if w >= c.commit_width and abs(dx) <= c.commit_centre and abs(dy) <= c.commit_centre:
            self.commit_left = c.commit_decisions
            return np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)
        growth = min(w / c.commit_width, 1.0)
        forward = c.approach_speed + (c.min_speed - c.approach_speed) * growth
        forward *= float(np.clip(1.0 - 2.0 * abs(dx), 0.0, 1.0))  # turn first when far off-centre
        yaw = float(np.clip(c.k_yaw * dx, -1, 1))
        vertical = float(np.clip(-c.k_vertical * dy, -1, 1))
        if c.escape:
            self.reflex.reset_spin()
            if self.reflex.stalled(cue, forward > 0.05):
                return self.reflex.start()
        return np.array([forward, 0.0, vertical, yaw], dtype=np.float32)


def servo_threshold(spec: str | float | None, detector: str | None = None) -> float:
    """The servo's box-confidence threshold (``ServoConfig.threshold``) from a user's choice:
    None -> ServoConfig's 0.5 (every servo figure in docs/RESULTS.md); 'detector' -> the operating
    threshold saved in the ``detector`` file (max F1 on its own test split: a detector trained
    on many negatives, e.g. session 13's murky fine-tune at 0.185, sits below 0.5, and a servo
    gated at 0.5 then ignores most of its boxes); or a number in (0, 1)."""
    if spec is None:
        return ServoConfig().threshold
    if isinstance(spec, str) and spec.strip().lower() == "detector":
        if detector is None:
            raise ValueError("servo threshold 'detector' needs the detector file whose saved threshold it reads")
        from gatevision.tinyyolo.runtime import GateDetector

        return float(GateDetector(detector).threshold)
    try:
        value = float(spec)
    except (TypeError, ValueError):
        raise ValueError(f"servo threshold must be a number in (0, 1) or 'detector', got {spec!r}") from None
    if not 0.0 < value < 1.0:
        raise ValueError(f"servo threshold must be in (0, 1) (or 'detector'), got {value}")
    return value


def servo_config(name: str, threshold: str | float | None = None,
                 detector: str | None = None) -> tuple[ServoConfig, float | None]:
    """(ServoConfig, threshold or None): the named servo baseline (``SERVO_POLICIES``) with its box
    threshold set by :func:`servo_threshold` (None where it stays the default)."""
    base = SERVO_POLICIES[name]
    if threshold is None:
        return base, None
    value = servo_threshold(threshold, detector)
    return replace(base, threshold=value), (None if value == base.threshold else value)


def servo_label(name: str, threshold: float | None) -> str:
    """A servo's name in tables and file names: ``servo``, or ``servo@0.185`` with another threshold."""
    return name if threshold is None else f"{name}@{threshold:.3g}"


def run_servo_episode(env, servo: VisualServo, seed: int | None = None, box_fn=None) -> dict:
    """One episode of the servo in ``env``; ``box_fn(obs)`` gives the box (default: the
    oracle key). Returns the final info plus ``return`` and ``decisions``."""
    obs, info = env.reset(seed=seed)
    servo.reset()
    box_fn = box_fn or (lambda o: o["oracle"])
    total, n, done = 0.0, 0, False
    while not done:
        obs, r, terminated, truncated, info = env.step(servo(box_fn(obs), float(obs["depth"][0]),
                                                             float(obs["imu"][8])))
        total += r
        n += 1
        done = terminated or truncated
    return {**info, "return": total, "decisions": n}
