"""Scene sampling, one home for the dataset generator and the navigation env: where the gate
stands (Algorithm 1's gate placement, the Unity project's jitter), where the task props go,
and where a vehicle starts (the start presets).

Everything here is a pure function of a numpy ``Generator`` and frozen range configs, so a
seed fixes a scene. Checks that need the world (collisions, "is the gate in view") are the
caller's: ``sample_start`` takes them as an ``accept`` callback.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gatevision.sim.geometry import Pose, rot_z, rpy_matrix
from gatevision.sim.pool import QUARTERS, PoolSpec

PROP_LAYOUT = {
    "path_marker_1": (-3.0, 0.0, -2.0), "path_marker_2": (3.0, 0.0, -2.0), "buoys": (5.0, -3.5, 0.0),
    "dice": (6.0, 3.0, -1.0), "slot_machine": (-2.0, -5.0, 0.0), "roulette": (-3.5, 5.0, -1.5),
    "coin_dispenser": (8.0, 0.0, -2.0), "board": (-7.0, -6.0, 0.0),
}
"""The env's task props around the gate, in the gate's approach frame (x along the approach,
y left, z up), m: the TRANSDEC course around the qualification gate."""


@dataclass(frozen=True)
class GateSiteRanges:
    """Gate placement (PAPER.md, "What the paper's own simulator did": gate jitter +-1 m and
    +-5 deg with a 180-degree flip)."""

    jitter: float = 1.0
    """Uniform +-jitter m on each axis around the quarter's gate site."""
    yaw_jitter_deg: float = 5.0
    """Uniform +-deg on the gate's heading."""

    def __post_init__(self) -> None:
        if self.jitter < 0 or self.yaw_jitter_deg < 0:
            raise ValueError(f"gate jitter and yaw jitter must be >= 0, got {self.jitter}, {self.yaw_jitter_deg}")


@dataclass(frozen=True)
class GateSite:
    """One drawn gate placement."""

    quarter: str
    centre: np.ndarray
    """World position of the opening's centre, m."""
    site_yaw: float
    """The quarter's approach heading (the gate normal before jitter), rad."""
    yaw: float
    """The gate normal's heading with its jitter, rad (the flip is separate)."""
    flipped: bool
    """The gate's look turned 180 degrees (same opening, the panel on the other side)."""

    @property
    def pose(self) -> Pose:
        return Pose.from_yaw(self.centre, self.yaw + (np.pi if self.flipped else 0.0))


def draw_gate_site(rng: np.random.Generator, pool: PoolSpec, ranges: GateSiteRanges = GateSiteRanges()) -> GateSite:
    """A quarter at random (the mirrored pool), the site jittered per axis, a coin for the
    flip, then the heading jitter (this draw order is the generator's, so its datasets keep
    their bytes)."""
    quarter = QUARTERS[int(rng.integers(4))]
    site_yaw = pool.gate_yaw(quarter)
    centre = pool.gate_centre(quarter) + rng.uniform(-ranges.jitter, ranges.jitter, size=3)
    flipped = bool(rng.integers(2))
    yaw = site_yaw + np.radians(rng.uniform(-ranges.yaw_jitter_deg, ranges.yaw_jitter_deg))
    return GateSite(quarter, centre, float(site_yaw), float(yaw), flipped)


@dataclass(frozen=True)
class PropRanges:
    """Task props around the gate (the Unity project: +-1 m, +-5 deg)."""

    layout: tuple[tuple[str, tuple[float, float, float]], ...] = tuple(PROP_LAYOUT.items())
    """(name, offset in the gate's approach frame) pairs."""
    jitter: float = 1.0
    """Uniform +-m on each axis of every offset."""
    yaw_jitter_deg: float = 5.0
    floor_clearance: float = 0.5
    """A prop's centre stays this far above the deep floor, m."""
    surface_clearance: float = 0.6
    """... and this far below the surface, m."""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.layout)


def place_props(rng: np.random.Generator, centre: np.ndarray, approach_yaw: float, pool: PoolSpec,
                ranges: PropRanges = PropRanges()) -> dict[str, Pose]:
    """The layout around a gate at ``centre`` whose approach heads along ``approach_yaw``."""
    frame = rot_z(approach_yaw)
    poses = {}
    for name, offset in ranges.layout:
        local = np.asarray(offset) + rng.uniform(-ranges.jitter, ranges.jitter, size=3)
        pos = centre + frame @ local
        pos[2] = float(np.clip(pos[2], -pool.deep_depth + ranges.floor_clearance, -ranges.surface_clearance))
        yaw = approach_yaw + np.radians(rng.uniform(-ranges.yaw_jitter_deg, ranges.yaw_jitter_deg))
        poses[name] = Pose.from_yaw(pos, yaw)
    return poses


FLAT_PROPS = ("path_marker_1", "path_marker_2")
"""Props that lie flat (turned about the vertical only) when scattered."""


def scatter_props(rng: np.random.Generator, centre: np.ndarray, eye: np.ndarray, names: tuple[str, ...],
                  pool: PoolSpec, radius: float = 4.0, clearance: float = 1.0, tries: int = 10) -> dict[str, Pose]:
    """Algorithm 1's noise objects: each prop 0..``radius`` m around the gate centre (the
    Unity project's 0-4 m), +-2 m in height, at a random heading (flat props) or tilted up
    to 15 deg; a draw closer than ``clearance`` to the camera at ``eye`` is redrawn, and a prop
    with no clear draw in ``tries`` is left out."""
    props: dict[str, Pose] = {}
    for name in names:
        for _ in range(tries):
            r, theta = rng.uniform(0.0, radius), rng.uniform(0.0, 2 * np.pi)
            z = np.clip(centre[2] + rng.uniform(-2.0, 2.0), -pool.deep_depth + 0.5, -0.5)
            pos = np.array([centre[0] + r * np.cos(theta), centre[1] + r * np.sin(theta), z])
            if name in FLAT_PROPS:
                rot = rot_z(rng.uniform(0, 2 * np.pi))
            else:
                tilt = np.radians(15.0)
                rot = rpy_matrix(rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt), rng.uniform(0, 2 * np.pi))
            if np.linalg.norm(pos - eye) >= clearance:
                props[name] = Pose.from_matrix(pos, rot)
                break
    return props


HEADINGS = ("coin90", "uniform", "at-gate")


@dataclass(frozen=True)
class StartPreset:
    """Where a vehicle starts, relative to the gate's approach line (along = towards the gate,
    left, up)."""

    distance: tuple[float, float]
    """Distance in front of the gate plane, m (a uniform draw; equal ends: fixed)."""
    lateral: tuple[float, float] = (0.0, 0.0)
    """Offset to the left of the approach line, m."""
    depth: tuple[float, float] = (0.12, 1.0)
    """Depth below the surface, m."""
    jitter: float = 0.0
    """Extra uniform +-m on each axis (the Unity project's +-1 m; its depth is then redrawn)."""
    heading: str = "coin90"
    """'coin90': along the approach or turned 90 deg by a coin (the Unity project);
    'uniform': any heading; 'at-gate': at the gate's centre +- heading_jitter_deg."""
    heading_jitter_deg: float = 0.0
    gate_out_of_view: bool = False
    """Redraw until the gate is NOT in the camera's view (the caller's ``accept`` checks)."""

    def __post_init__(self) -> None:
        if self.heading not in HEADINGS:
            raise ValueError(f"unknown heading rule {self.heading!r}; known: {', '.join(HEADINGS)}")
        for name in ("distance", "lateral", "depth"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"StartPreset.{name} must be (low, high) with low <= high, got {(lo, hi)}")
        if self.depth[0] < 0:
            raise ValueError(f"StartPreset.depth must be >= 0 (below the surface), got {self.depth}")


START_PRESETS = {
    "unity": StartPreset(distance=(5.9, 5.9), depth=(0.12, 1.0), jitter=1.0, heading="coin90"),
    "paper-text": StartPreset(distance=(5.9, 5.9), depth=(0.12, 1.0), jitter=1.0, heading="uniform",
                              gate_out_of_view=True),
    "hard": StartPreset(distance=(5.0, 15.0), lateral=(-5.0, 5.0), depth=(0.12, 2.0), heading="uniform",
                        gate_out_of_view=True),
    "far": StartPreset(distance=(5.0, 15.0), lateral=(-2.0, 2.0), depth=(0.12, 2.0), heading="at-gate",
                       heading_jitter_deg=20.0),
}
"""``unity``: the paper's Unity code (5.9 m in front, +-1 m, 0.12-1 m deep, heading along the
gate normal or turned 90 deg); ``paper-text``: the same place with the gate out of view, as
the paper's text says; ``hard``: 5-15 m, up to 5 m aside, gate out of view; ``far``: 5-15 m,
up to 2 m aside, heading at the gate +-20 deg."""


class StartSamplingError(RuntimeError):
    """No draw met the start's conditions within the allowed tries."""


def sample_start(rng: np.random.Generator, gate_centre: np.ndarray, approach_yaw: float, preset: StartPreset,
                 turn_sign: float = 1.0, accept: Callable[[np.ndarray, float], bool] | None = None,
                 max_tries: int = 200) -> tuple[np.ndarray, float]:
    """Draw (position, yaw) for ``preset`` until ``accept(position, yaw)`` holds (collisions,
    pool bounds, gate visibility: the caller's world checks). ``turn_sign`` is the side of the
    90-degree coin-flip turn (the mirrored quarters turn the other way)."""
    frame = rot_z(approach_yaw)
    along, left = frame[:, 0], frame[:, 1]
    for _ in range(max_tries):
        pos = (gate_centre - along * rng.uniform(*preset.distance) + left * rng.uniform(*preset.lateral)
               + (rng.uniform(-preset.jitter, preset.jitter, size=3) if preset.jitter else 0.0))
        pos[2] = -rng.uniform(*preset.depth)
        if preset.heading == "coin90":
            yaw = approach_yaw + (np.radians(90.0) * turn_sign if rng.integers(2) else 0.0)
        elif preset.heading == "uniform":
            yaw = rng.uniform(-np.pi, np.pi)
        else:
            to_gate = gate_centre - pos
            yaw = np.arctan2(to_gate[1], to_gate[0]) + np.radians(
                rng.uniform(-preset.heading_jitter_deg, preset.heading_jitter_deg))
        if accept is None or accept(pos, float(yaw)):
            return np.asarray(pos, dtype=float), float(yaw)
    raise StartSamplingError(f"could not draw a start state that meets the start preset's conditions in "
                             f"{max_tries} tries")


def start_preset(name: str) -> StartPreset:
    if name not in START_PRESETS:
        close = difflib.get_close_matches(name, START_PRESETS, n=1)
        raise ValueError(f"unknown start preset {name!r}; known: {', '.join(START_PRESETS)}"
                         + (f". Did you mean {close[0]}?" if close else ""))
    return START_PRESETS[name]


@dataclass(frozen=True)
class SceneConfig:
    """The env's scene ranges (the generator keeps its own flat fields in ``DatagenConfig``,
    which its datasets record, and builds ``GateSiteRanges`` from them)."""

    gate: GateSiteRanges = field(default_factory=GateSiteRanges)
    props: PropRanges = field(default_factory=PropRanges)
    gate_top_clearance: float = 0.3
    """The gate's top bar stays at least this far below the surface, m."""
    start_tries: int = 200
    """Redraws of a start before giving up with an error."""

    def __post_init__(self) -> None:
        if self.start_tries < 1:
            raise ValueError(f"start_tries must be >= 1, got {self.start_tries}")
