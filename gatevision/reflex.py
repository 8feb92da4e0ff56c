"""Hand-written reflexes: what a robot does where its controller cannot help it.

- The escape reflex (``Escape``): a robot that cannot see an obstacle sees the image stop
  changing (the detector's box stands still while it drives, or a turn on the spot does not
  turn), then backs off, steps aside, drives past and hands back.
- The star search (``StarSearch``): in water too turbid to see the gate from where the robot
  is, a full turn without a confident box is followed by legs driven out and back from there
  at the gate's depth, until a confident box shows.

Used by the visual servo (``ServoConfig.escape``, ``search='star'``), on top of a learned
controller in the evaluation (``nav.evaluate.reflex_policy``, the suite's ``<controller>+escape``,
``+star``, ``+escape+star``) and on the robot (``GatePilot(escape=..., star=...)``). numpy only,
so the onboard pilot needs nothing else."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


REFLEX_VERSION = 2
"""Bumped when the escape reflex's behaviour changes (the suite's cells of escaping controllers follow
it). 2: a full-view box and a turn that changes direction do not count as stalls (session 17)."""

STAR_VERSION = 2
"""Bumped when the star search's or ``ReflexLayer``'s behaviour changes (the suite's cells of
``+star`` controllers follow it). 1: session 18's first suite run (``c19600e``: the turn counted
as the sum of |yaw change|); 2: the net turn (a wobble or IMU noise no longer adds up), the watch
restarted after a resumed leg's last decision (after a review)."""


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


def escape_key() -> dict:
    """What a cached evaluation of an escaping controller depends on: the default ``EscapeConfig``
    and ``REFLEX_VERSION`` (the suite's cells and the main job's '+ escape' rows)."""
    from dataclasses import asdict

    return {**asdict(EscapeConfig()), "version": REFLEX_VERSION}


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


@dataclass(frozen=True)
class StarConfig:
    """The star search: after a full turn (a net 360 deg of yaw) without a box of confidence
    ``threshold``, drive the ``legs`` out and back from where the turn ended, each
    ``leg_decisions`` out and as many back at ``leg_depth``, then watch for a full turn again;
    a confident box ends the search at once. Designed on the suite's ``murky`` cell (docs/RESULTS.md,
    session 16): the ``unity`` start puts the robot 5.9 +- 1 m from the gate, facing it or
    turned 90 deg, and a leg along the start heading (or square to it) crosses the gate plane
    inside the opening where the gate never showed."""

    threshold: float = 0.5
    """Box confidence that counts as seen (ends the search; the servo's default threshold)."""
    legs: tuple[float, ...] = (0.0, 90.0, -90.0, 180.0)
    """Headings of the legs, degrees counter-clockwise from the start heading (the zero of the
    IMU's yaw angle, ``imu[8]``); a turn's peak confidence >= ``cue_confidence`` puts its heading
    first (and drops the legs within 45 deg of it). The order suits a robot put in the water
    facing the gate or square to it (the ``unity`` start's coin flip)."""
    leg_decisions: int = 30
    """Decisions driven out (and back) on each leg (30 x 0.2 s = 6 s, about 7 m at full set
    point: past a gate 5.9 +- 1 m away)."""
    leg_depth: float = 2.7
    """Depth held on the legs, m: the pool's gate depth (``PoolSpec.gate_depth``), so a leg
    that meets an unseen gate crosses the plane at the opening's nominal height."""
    speed: float = 1.0
    """Forward set point on the legs."""
    cue_confidence: float = 0.1
    """Lowest peak confidence of a turn that is followed as the gate's bearing."""
    resume_decisions: int = 5
    """Decisions of turning on the spot without a confident box, after a glimpse on a leg
    handed back to the controller, that resume the legs (1 s: the controller lost the gate
    and searches again). Added after tracing a ``murky`` episode (coastal 3C, seed 300002,
    docs/RESULTS.md session 18): the -90 deg leg brought the robot to 2.9 m from the gate, the box
    reached 0.5 for a frame, the learned controller took over, lost it and spun there until
    the time ran out."""

    def __post_init__(self) -> None:
        for name in ("leg_decisions", "resume_decisions"):
            if getattr(self, name) < 1:
                raise ValueError(f"StarConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not self.legs or not all(np.isfinite(h) for h in self.legs):
            raise ValueError(f"StarConfig.legs must be finite headings in degrees, got {self.legs!r}")
        if not self.leg_depth > 0:
            raise ValueError(f"StarConfig.leg_depth must be > 0 m (below the surface), got {self.leg_depth}")
        if not 0.0 < self.threshold < 1.0:
            raise ValueError(f"StarConfig.threshold must be in (0, 1), got {self.threshold}")
        if not 0.0 <= self.cue_confidence < 1.0:
            raise ValueError(f"StarConfig.cue_confidence must be in [0, 1), got {self.cue_confidence}")
        if not 0.0 < self.speed <= 1.0:
            raise ValueError(f"StarConfig.speed must be in (0, 1], got {self.speed}")


class StarSearch:
    """The star search's legs (``plan``, ``leg``: the servo's ``search='star'`` drives them
    from its own search turn) and, on top of any controller that reads the detector's box,
    the watch for a blind full turn that starts them (``override``)."""

    def __init__(self, config: StarConfig | None = None) -> None:
        self.config = config or StarConfig()
        self.reset()

    def reset(self) -> None:
        """A new episode: no legs, nothing turned, no peak."""
        self.legs: list[list[float]] = []  # [heading, decisions left] segments
        self.paused, self.spin_count = False, 0  # legs kept while the controller follows a glimpse
        self._watch(None)
        self.searches = 0

    @property
    def active(self) -> bool:
        """The search is driving (legs planned and not handed back after a glimpse)."""
        return bool(self.legs) and not self.paused

    def plan(self, cue: float | None) -> None:
        """Set up the legs: each leg's heading out, then back (heading + 180); ``cue`` (a
        heading, deg) first where a turn's peak gave one."""
        c = self.config
        headings = [] if cue is None else [cue]
        headings += [h for h in c.legs if cue is None or abs(wrap_deg(h - cue)) > 45.0]
        self.legs = [[wrap_deg(h + back), float(c.leg_decisions)] for h in headings for back in (0.0, 180.0)]
        self.paused = False
        self.searches += 1

    def leg(self, depth: float, yaw: float) -> np.ndarray:
        """One decision of the current segment: turn on the spot to its heading, then drive it
        (the decisions count only while driving) at ``leg_depth``."""
        if not self.legs:
            raise RuntimeError("StarSearch.leg() with no legs planned: call plan() first")
        c = self.config
        heading, left = self.legs[0]
        err = wrap_deg(yaw - heading)
        vertical = float(np.clip(2.0 * (depth - c.leg_depth), -1, 1))
        yaw_action = float(np.clip(err / 30.0, -1, 1))  # imu[8] is ccw, the action's yaw cw
        if abs(err) > 20.0:
            return np.array([0.0, 0.0, vertical, yaw_action], dtype=np.float32)
        self.legs[0][1] = left - 1
        if self.legs[0][1] <= 0:
            self.legs.pop(0)
        return np.array([c.speed, 0.0, vertical, yaw_action], dtype=np.float32)

    def override(self, action: np.ndarray, conf: float, depth: float, yaw: float) -> np.ndarray:
        """The search on top of a controller: ``action`` is the controller's for this decision
        (it stepped anyway), ``conf`` the detector's box confidence, ``depth`` (m) and ``yaw``
        (``imu[8]``, deg) the sensors. The yaw turned while no confident box shows (whatever the
        controller does) adds up, net of direction (a wobbling approach or the IMU's noise does not
        make a turn), and a full turn starts the legs (from the turn's peak-
        confidence heading first, if any). A confident box hands back to the controller at once;
        if that happens on a leg, the legs are kept, and resume where they were if the
        controller then turns on the spot for ``resume_decisions`` without a confident box (it
        lost the glimpse and searches again: in turbid water the gate shows for a few frames
        only) or turns a full circle. After the last leg the watch starts again where it ended."""
        if not all(np.isfinite((conf, depth, yaw))):
            raise ValueError(f"the star search's inputs must be finite: confidence {conf}, depth {depth}, yaw {yaw}")
        c = self.config
        if conf >= c.threshold:
            self.paused = bool(self.legs)
            self._watch(None)
            self.spin_count = 0
            return action
        if self.legs and not self.paused:
            return self._drive(depth, yaw)
        if self.prev_yaw is not None:  # net turn: a wobble or IMU noise does not add up, a spin does
            self.turned += wrap_deg(yaw - self.prev_yaw)
        self.prev_yaw = yaw
        if conf > self.peak_conf:
            self.peak_conf, self.peak_yaw = conf, yaw
        if self.paused:
            spinning = abs(float(action[0])) <= 0.1 and abs(float(action[3])) >= 0.2
            self.spin_count = self.spin_count + 1 if spinning else 0
            if self.spin_count < c.resume_decisions and abs(self.turned) < 360.0:
                return action
            self.paused = False
            return self._drive(depth, yaw)
        if abs(self.turned) < 360.0:
            return action
        self.plan(self.peak_yaw if self.peak_conf >= c.cue_confidence else None)
        return self._drive(depth, yaw)

    def _drive(self, depth: float, yaw: float) -> np.ndarray:
        """One decision of the legs; after the last one the watch starts again from here."""
        out = self.leg(depth, yaw)
        if not self.legs:
            self._watch(yaw)
        return out

    def _watch(self, yaw: float | None) -> None:
        """Start counting a turn afresh at ``yaw`` (None: at the next decision)."""
        self.turned, self.prev_yaw, self.peak_conf, self.peak_yaw = 0.0, yaw, 0.0, None


@dataclass(frozen=True)
class Reflexes:
    """The hand-written layers on top of a learned controller (``None``: that layer off). The
    escape outranks the search: while one runs the search waits, and the stall rule does not
    count a leg's drive (uniform haze gives a still box)."""

    escape: EscapeConfig | None = None
    star: StarConfig | None = None

    @property
    def suffix(self) -> str:
        """The suite's name suffix: ``+escape``, ``+star``, ``+escape+star`` or ''."""
        return (ESCAPE_SUFFIX if self.escape else "") + (STAR_SUFFIX if self.star else "")


class ReflexLayer:
    """``Reflexes`` for one vehicle: ``override(action, box, depth, yaw)`` per decision,
    ``reset()`` per episode."""

    def __init__(self, reflexes: Reflexes) -> None:
        self.reflexes = reflexes
        self.escape = Escape(reflexes.escape) if reflexes.escape else None
        self.star = StarSearch(reflexes.star) if reflexes.star else None

    def reset(self) -> None:
        for layer in (self.escape, self.star):
            if layer is not None:
                layer.reset()

    def override(self, action: np.ndarray, box: np.ndarray, depth: float | None, yaw: float | None) -> np.ndarray:
        """The layers' action for this decision: ``box`` is the detector's raw box [C, x, y, w,
        h], ``depth`` (m) and ``yaw`` (``imu[8]``, deg; None: no IMU, no search and no
        blocked-turn rule)."""
        if self.escape is not None and self.escape.active:
            return self.escape.step()
        searching = False
        if self.star is not None and yaw is not None and depth is not None:
            action = self.star.override(action, float(box[0]), float(depth), float(yaw))
            searching = self.star.active
        if self.escape is not None:
            if searching:
                self.escape.reset_stall()
                if self.escape.spin_blocked(float(yaw), action):
                    return self.escape.start()
                return action
            return self.escape.override(action, box, yaw)
        return action


ESCAPE_SUFFIX = "+escape"
"""A learned controller's suite name with this suffix runs with the servo's escape reflex on top
(``nav.evaluate.reflex_policy``), e.g. ``bbox+escape`` or ``runs/x/student.zip+escape``."""
STAR_SUFFIX = "+star"
"""... and with this one, the star search on top (``bbox+star``, ``bbox+escape+star``)."""


def split_reflexes(name: str) -> tuple[str, Reflexes]:
    """(controller name, reflexes) of a suite name: ``bbox+escape+star`` -> ('bbox', escape and
    star on); each suffix at most once, in either order."""
    base, on = name, set()
    while True:
        suffix = next((x for x in (ESCAPE_SUFFIX, STAR_SUFFIX) if base.endswith(x)), None)
        if suffix is None:
            break
        if suffix in on:
            raise ValueError(f"{name!r}: {suffix!r} given twice; name each reflex once, e.g. bbox+escape+star")
        on.add(suffix)
        base = base[:-len(suffix)]
    return base, make_reflexes(ESCAPE_SUFFIX in on, STAR_SUFFIX in on)


def make_reflexes(escape: bool, star: bool) -> Reflexes:
    """The default-configured reflexes that are switched on."""
    return Reflexes(escape=EscapeConfig() if escape else None, star=StarConfig() if star else None)
