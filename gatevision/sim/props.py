"""Other RoboSub task props, used as distractors and obstacles (PAPER.md, Algorithm 1:
"add noise objects"; the Unity project placed six: two path markers, dice, coin
dispenser, slot machine, roulette). Built from primitives, body frame origin at the
prop's centre."""

from __future__ import annotations

from gatevision.sim.shapes import Part, box, cylinder, sphere

_ORANGE = (1.0, 0.5, 0.1, 1.0)
_WHITE = (0.93, 0.93, 0.93, 1.0)
_BLACK = (0.08, 0.08, 0.08, 1.0)
_RED = (0.85, 0.1, 0.1, 1.0)
_GREEN = (0.1, 0.7, 0.2, 1.0)
_YELLOW = (0.95, 0.85, 0.1, 1.0)
_BLUE = (0.1, 0.3, 0.85, 1.0)
_GREY = (0.55, 0.55, 0.55, 1.0)


def _path_marker() -> list[Part]:
    return [box((1.2, 0.15, 0.02), (0, 0, 0), _ORANGE)]


def _dice() -> list[Part]:
    parts = [box((0.3, 0.3, 0.3), (0, 0, 0), _WHITE)]
    for dy, dz in ((-0.07, 0.07), (0.0, 0.0), (0.07, -0.07)):
        parts.append(box((0.01, 0.05, 0.05), (0.151, dy, dz), _BLACK))
    parts.append(box((0.3, 0.3, 0.3), (0.0, 0.45, -0.1), _RED))
    return parts


def _buoys() -> list[Part]:
    return [sphere(0.11, (0, -0.5, 0), _RED), sphere(0.11, (0, 0, 0.1), _GREEN),
            sphere(0.11, (0, 0.5, 0), _YELLOW), cylinder(0.006, 1.5, (0, 0, -0.75), _GREY)]


def _coin_dispenser() -> list[Part]:
    return [box((0.35, 0.35, 0.5), (0, 0, 0), _BLUE), cylinder(0.12, 0.2, (0, 0, 0.35), _YELLOW)]


def _slot_machine() -> list[Part]:
    parts = [box((0.05, 1.2, 0.8), (0, 0, 0), _YELLOW), cylinder(0.03, 1.5, (0, 0, -1.15), _GREY)]
    for i, colour in enumerate((_RED, _GREEN, _BLUE)):
        parts.append(box((0.01, 0.25, 0.3), (0.03, -0.35 + 0.35 * i, 0.1), colour))
    return parts


def _roulette() -> list[Part]:
    return [cylinder(0.6, 0.04, (0, 0, 0), _BLACK), cylinder(0.45, 0.02, (0, 0, 0.03), _RED),
            cylinder(0.2, 0.02, (0, 0, 0.05), _GREEN)]


def _board() -> list[Part]:
    return [box((0.04, 1.0, 0.7), (0, 0, 0), _WHITE), box((0.01, 0.5, 0.35), (0.025, 0, 0), _BLUE)]


PROPS = {
    "path_marker_1": _path_marker,
    "path_marker_2": _path_marker,
    "dice": _dice,
    "buoys": _buoys,
    "coin_dispenser": _coin_dispenser,
    "slot_machine": _slot_machine,
    "roulette": _roulette,
    "board": _board,
}
"""Name -> builder of the prop's parts. Eight props (>= the six of the paper's simulator)."""


def prop_parts(name: str) -> list[Part]:
    try:
        return PROPS[name]()
    except KeyError:
        raise ValueError(f"unknown prop {name!r}; known: {', '.join(PROPS)}") from None
