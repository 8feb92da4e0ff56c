"""The escape reflex: what a robot that cannot see an obstacle does when one blocks it. It sees
the image stop changing (the detector's box stands still while it drives, or a turn on the
spot does not turn), then backs off, steps aside, drives past and hands back. Used by the
visual servo (``ServoConfig.escape``), on top of a learned controller in the evaluation
(``nav.evaluate.escape_policy``, the suite's ``<controller>+escape``) and on the robot
(``GatePilot(escape=True)``). numpy only, so the onboard pilot needs nothing else."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


REFLEX_VERSION = 2
"""Bumped when the reflex's behaviour changes (the suite's cells of escaping controllers follow
it). 2: a full-view box and a turn that changes direction do not count as stalls (session 17)."""


def wrap_deg(deg: float) -> float:
    """An angle difference in degrees wrapped to [-180, 180)."""
    return (deg + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class EscapeConfig:
    """The stall rule and the manoeuvre. A driving decision, then ``stall_decisions`` more in a row,
    whose cue box (the detector's raw box, whatever its confidence) keeps its centre within
    ``stall_tolerance`` and its size (w + h) within ``stall_growth`` of where the stall began,
    or turn-on-the-spot decisions (always the same way) that turn less than 2 degrees in all,
    count as blocked
    (driving at 0.375 m/s or more, a box 9 m away widens by 5% in 1.2 s, and where the servo
    approaches from 15 m it drives at 1 m/s: 8%; the detector's box on a still view jitters by
    up to 2% in w + h). Then it backs off for ``escape_back`` decisions, steps sideways for
    ``escape_side`` decisions (right first; each later escape of the episode steps the other
    way and twice as far, i.e. across to the other side), drives ``escape_forward`` decisions
    straight on and hands back."""

    stall_decisions: int = 6
    """Still decisions after the stall's first one that count as blocked (6 x 0.2 s = 1.2 s)."""
    stall_tolerance: float = 0.02
    """Largest move of the box's centre (image fractions) that counts as still."""
    stall_growth: float = 0.04
    """Largest relative change of the box's size (w + h) that counts as still."""
    escape_back: int = 3
    """Decisions backed off (half set point) once blocked."""
    escape_side: int = 4
    """Decisions of the first sideways step (0.6 set point, about 0.5 m: the vehicle's 0.30 m
    width past a rope or a post, with margin)."""
    escape_forward: int = 8
    """Decisions driven straight on (half set point, about 1.2 m) after the sideways step."""

    def __post_init__(self) -> None:
        for name in ("stall_decisions", "escape_back", "escape_side", "escape_forward"):
            if getattr(self, name) < 1:
                raise ValueError(f"EscapeConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not self.stall_tolerance > 0 or not self.stall_growth > 0:
            raise ValueError(f"EscapeConfig.stall_tolerance and stall_growth must be > 0, got "
                             f"{self.stall_tolerance} and {self.stall_growth}")


class Escape:
    """The escape reflex: the stall rule on a cue box and the yaw angle, and the back-off /
    step-aside / drive-past sequence (``EscapeConfig``). The servo runs it inside its own
    modes (``ServoConfig.escape``); ``nav.evaluate.escape_policy`` and ``GatePilot(escape=True)``
    put it on top of any controller that reads the detector's box."""

    def __init__(self, config: EscapeConfig | None = None) -> None:
        config = config or EscapeConfig()
        self.config = config
        self.reset()

    def reset(self) -> None:
        """A new episode: not escaping, no stall counted, no escape yet."""
        self.phase: str | None = None  # 'back', 'side', 'past' while escaping
        self.left, self.escapes = 0, 0
        self._end_stall()

    @property
    def active(self) -> bool:
        return self.phase is not None

    def _end_stall(self) -> None:
        self.reset_stall()
        self.reset_spin()

    def reset_stall(self) -> None:
        """This decision was no drive towards a box: the still-box count starts again."""
        self.stall_box: tuple[float, ...] | None = None
        self.stall_count = 0

    def reset_spin(self) -> None:
        """This decision was no turn on the spot: the blocked-turn count starts again."""
        self.spin_ref: float | None = None
        self.spin_sign = 0.0
        self.spin_count = 0

    def stalled(self, cue: np.ndarray, moving: bool) -> bool:
        """Count a driving decision towards the stall rule: the cue box's centre within
        ``stall_tolerance`` and its size (w + h: a box clipped at the image's width still grows
        in height) within ``stall_growth`` (relative) of the stall's first decision; blocked
        once ``stall_decisions`` decisions after that first one are still. No box (w = 0, an
        oracle that sees nothing) and a box that fills the whole view (passing through the
        gate, where a clipped box stops changing) do not count; nor does a decision that does
        not drive (``moving`` False)."""
        c = self.config
        x, y, w, h = (float(v) for v in cue[1:5])
        if not all(np.isfinite((x, y, w, h))):
            raise ValueError(f"the escape reflex's cue box must be finite, got {list(cue)}")
        ref = self.stall_box
        if (not moving or w <= 0.0 or (w >= 0.98 and h >= 0.98) or ref is None
                or max(abs(x - ref[0]), abs(y - ref[1])) > c.stall_tolerance
                or abs(w + h - ref[2]) > c.stall_growth * ref[2]):
            self.stall_box, self.stall_count = (x, y, w + h), 0
            return False
        self.stall_count += 1
        return self.stall_count >= c.stall_decisions

    def spin_blocked(self, yaw: float, action: np.ndarray) -> bool:
        """A turn on the spot (|forward| <= 0.05, |yaw| >= 0.1, always the same way) that turns
        less than 2 deg from its first decision in the ``stall_decisions`` after it is blocked."""
        if not np.isfinite(yaw):
            raise ValueError(f"the escape reflex's yaw angle must be finite, got {yaw}")
        turning = abs(action[3]) >= 0.1 and abs(action[0]) <= 0.05
        sign = float(np.sign(action[3])) if turning else 0.0
        if not turning or sign != self.spin_sign or self.spin_ref is None or abs(wrap_deg(yaw - self.spin_ref)) > 2.0:
            self.spin_ref, self.spin_sign, self.spin_count = (yaw if turning else None), sign, 0
            return False
        self.spin_count += 1
        return self.spin_count >= self.config.stall_decisions

    def override(self, action: np.ndarray, cue: np.ndarray, yaw: float | None) -> np.ndarray:
        """The reflex on top of a controller: ``action`` is the controller's for this decision
        (it stepped anyway, so its memory sees every frame), ``cue`` the detector's box and
        ``yaw`` the IMU's yaw angle (None: no blocked-turn rule). Returns the escape's action
        while one runs or starts now, else ``action``."""
        if self.active:
            return self.step()
        if self.stalled(cue, action[0] > 0.05) or (yaw is not None and self.spin_blocked(yaw, action)):
            return self.start()
        return action

    def start(self) -> np.ndarray:
        """Begin an escape; its first action."""
        self.escapes += 1
        self.phase, self.left = "back", self.config.escape_back
        return self.step()

    def step(self) -> np.ndarray:
        """One decision of the escape: back off, step sideways, drive past."""
        if not self.active:
            raise RuntimeError("Escape.step() while not escaping: call start() when stalled")
        c = self.config
        self.left -= 1
        phase = self.phase
        if phase == "back":
            action = [-0.5, 0.0, 0.0, 0.0]
        elif phase == "side":
            action = [0.0, 0.6 if self.escapes % 2 else -0.6, 0.0, 0.0]
        else:
            action = [0.5, 0.0, 0.0, 0.0]
        if self.left <= 0:
            if phase == "back":
                self.phase, self.left = "side", c.escape_side * (1 if self.escapes == 1 else 2)
            elif phase == "side":
                self.phase, self.left = "past", c.escape_forward
            else:
                self.phase = None
                self._end_stall()
        return np.array(action, dtype=np.float32)
