"""A hand-written visual-servo controller on the gate's bounding box: the classical
reference the learned policies must beat.

Behaviour, from a box [C, x, y, w, h] (oracle or detector) and the depth sensor:
- search: no confident box -> turn on the spot (towards the side the gate was last seen)
  while holding a search depth;
- centre and approach: yaw rate and vertical set points proportional to the box's offset
  from the image centre; forward speed falls as the box grows;
- commit: once the box is wide and centred, drive straight ahead (heading and depth held)
  for a fixed time, so it passes through although the gate leaves the view up close.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


SERVO_TEACHERS = ("servo", "servo-detector")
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
worse (one seed, README): the detector box's frame-to-frame jitter, through the servo's
switches, makes its labels noisier (loss 0.028 vs 0.005 after round 2; round 2's student
alone passed 8 of 40 vs 35-40 of 40), so ``servo`` stays the default."""


@dataclass(frozen=True)
class ServoConfig:
    threshold: float = 0.5
    """Box confidence above which the gate counts as seen."""
    search_yaw: float = 0.5
    """Yaw set point while searching (positive = clockwise)."""
    search_depth: float = 1.8
    """Depth held while searching, m."""
    k_yaw: float = 2.0
    """Yaw set point per unit horizontal offset of the box centre (image widths)."""
    k_vertical: float = 2.5
    """Vertical set point per unit vertical offset of the box centre (image heights)."""
    approach_speed: float = 0.8
    """Forward set point while the box is small."""
    min_speed: float = 0.3
    """Forward set point when the box nearly fills the view."""
    commit_width: float = 0.7
    """Box width (image fraction) at which the controller commits to pass through."""
    commit_centre: float = 0.15
    """Largest offset of the box centre from the image centre to commit."""
    commit_decisions: int = 25
    """Decisions driven straight after committing (25 x 0.2 s = 5 s, about 6 m)."""


class VisualServo:
    """``servo(bbox, depth) -> action`` with internal mode; ``reset()`` between episodes."""

    def __init__(self, config: ServoConfig | None = None) -> None:
        self.config = config or ServoConfig()
        self.reset()

    def reset(self) -> None:
        self.last_side = 1.0
        self.commit_left = 0

    def __call__(self, bbox: np.ndarray, depth: float) -> np.ndarray:
        c = self.config
        conf, x, y, w, _ = (float(v) for v in bbox)
        if self.commit_left > 0:
            self.commit_left -= 1
            return np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)
        if conf < c.threshold:
            vertical = float(np.clip(2.0 * (depth - c.search_depth), -1, 1))  # too deep -> go up
            return np.array([0.0, 0.0, vertical, c.search_yaw * self.last_side], dtype=np.float32)
        dx, dy = x - 0.5, y - 0.5
        self.last_side = 1.0 if dx >= 0 else -1.0
        if w >= c.commit_width and abs(dx) <= c.commit_centre and abs(dy) <= c.commit_centre:
            self.commit_left = c.commit_decisions
            return np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)
        growth = min(w / c.commit_width, 1.0)
        forward = c.approach_speed + (c.min_speed - c.approach_speed) * growth
        forward *= float(np.clip(1.0 - 2.0 * abs(dx), 0.0, 1.0))  # turn first when far off-centre
        yaw = float(np.clip(c.k_yaw * dx, -1, 1))
        vertical = float(np.clip(-c.k_vertical * dy, -1, 1))
        return np.array([forward, 0.0, vertical, yaw], dtype=np.float32)


def run_servo_episode(env, servo: VisualServo, seed: int | None = None, box_fn=None) -> dict:
    """One episode of the servo in ``env``; ``box_fn(obs)`` gives the box (default: the
    oracle key). Returns the final info plus ``return`` and ``decisions``."""
    obs, info = env.reset(seed=seed)
    servo.reset()
    box_fn = box_fn or (lambda o: o["oracle"])
    total, n, done = 0.0, 0, False
    while not done:
        obs, r, terminated, truncated, info = env.step(servo(box_fn(obs), float(obs["depth"][0])))
        total += r
        n += 1
        done = terminated or truncated
    return {**info, "return": total, "decisions": n}
