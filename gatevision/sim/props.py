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


def _buoy_big() -> list[Part]:
    return [sphere(0.23, (0, 0, 0), _RED), cylinder(0.006, 1.2, (0, 0, -0.83), _GREY)]


def _buoy_orange() -> list[Part]:
    return [sphere(0.16, (0, 0, 0), _ORANGE), cylinder(0.006, 1.2, (0, 0, -0.76), _GREY)]


def _torpedo_board() -> list[Part]:
    """A board with two cut-outs (dark discs) and a coloured border, on a post."""
    return [box((0.03, 1.2, 1.2), (0, 0, 0), _YELLOW), cylinder(0.15, 0.01, (0.02, -0.3, 0.25), _BLACK, axis="x"),
            cylinder(0.09, 0.01, (0.02, 0.3, -0.25), _BLACK, axis="x"), box((0.02, 1.3, 0.05), (0, 0, 0.62), _RED),
            cylinder(0.03, 1.0, (0, 0, -1.1), _GREY)]


def _bin() -> list[Part]:
    """A shallow bin on the floor: a frame of four rims around a dark bottom."""
    return [box((0.9, 0.6, 0.02), (0, 0, -0.14), _BLACK), box((0.9, 0.04, 0.3), (0, 0.3, 0), _WHITE),
            box((0.9, 0.04, 0.3), (0, -0.3, 0), _WHITE), box((0.04, 0.6, 0.3), (0.45, 0, 0), _WHITE),
            box((0.04, 0.6, 0.3), (-0.45, 0, 0), _WHITE)]


def _float_line() -> list[Part]:
    """A lane rope: floats on a line (red and white), a long thin horizontal object."""
    parts = [cylinder(0.005, 3.0, (0, 0, 0), _GREY, axis="y")]
    for i in range(10):
        parts.append(cylinder(0.05, 0.12, (0, -1.35 + 0.3 * i, 0), _RED if i % 2 else _WHITE, axis="y"))
    return parts


def _pvc_post() -> list[Part]:
    """A lone orange tube standing up: half of a gate, not a gate."""
    return [cylinder(0.04, 1.6, (0, 0, 0), _ORANGE)]


def _pvc_corner() -> list[Part]:
    """An L of tubes (one post and half a bar): gate-like, not a gate."""
    return [cylinder(0.04, 1.4, (0, 0, 0), _ORANGE), cylinder(0.04, 1.3, (0, 0.65, 0.68), _BLACK, axis="y")]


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

HARD_NEGATIVES = {
    "buoy_big": _buoy_big,
    "buoy_orange": _buoy_orange,
    "torpedo_board": _torpedo_board,
    "bin": _bin,
    "float_line": _float_line,
    "pvc_post": _pvc_post,
    "pvc_corner": _pvc_corner,
}
"""Other objects of a RoboSub pool that a detector must learn are not the gate (``--hard-
negatives``): big and small buoys, a torpedo board, a bin, a lane rope of floats, and the
two most gate-like confusers, a lone tube post and an L of tubes."""


def prop_parts(name: str) -> list[Part]:
    builders = {**PROPS, **HARD_NEGATIVES}
    try:
        return builders[name]()
    except KeyError:
        raise ValueError(f"unknown prop {name!r}; known: {', '.join(builders)}") from None
