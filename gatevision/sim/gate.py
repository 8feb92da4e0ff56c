"""The gate: the RoboSub 2018 gate, a gate from parameters, or a gate from a mesh file.

Gate frame: origin at the centre of the opening, x along the gate's normal (the direction
a vehicle passes through it), y along its width, z up.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gatevision.sim.checks import check_probabilities, check_ranges
from gatevision.sim.shapes import Part, box, cylinder

ORANGE = (1.0, 0.42, 0.05, 1.0)
BLACK = (0.07, 0.07, 0.07, 1.0)
WHITE = (0.92, 0.92, 0.9, 1.0)


@dataclass(frozen=True)
class GateSpec:
    """A tube-frame gate, or a mesh. Defaults: the RoboSub 2018 gate (PAPER.md, "What the
    paper's own simulator did"): 3.20 m x 1.60 m outer size, 7.8 cm tubes, two-colour
    tubes, a 0.41 x 0.30 m panel under the top bar."""

    width: float = 3.20
    """Outer width of the frame, m."""
    height: float = 1.60
    """Outer height of the frame (top of the top bar to the foot of the posts), m."""
    tube_diameter: float = 0.078
    """Tube diameter, m."""
    stripe_length: float = 0.40
    """Length of each colour band along the tubes, m (0: one colour)."""
    color_a: tuple[float, float, float, float] = ORANGE
    """First tube colour (RGBA, 0-1)."""
    color_b: tuple[float, float, float, float] = BLACK
    """Second tube colour (RGBA, 0-1)."""
    panel_size: tuple[float, float] = (0.41, 0.30)
    """Width and height of the panel hanging under the top bar's centre, m; (0, 0) for none."""
    panel_color: tuple[float, float, float, float] = WHITE
    """Panel colour (RGBA)."""
    mesh_path: str | None = None
    """A mesh file (OBJ/STL/GLB/PLY, read with trimesh) used instead of the tube frame.
    Convention: metres, origin at the centre of the opening, x = normal, y = width, z = up."""
    mesh_scale: float = 1.0
    """Scale applied to the mesh's coordinates (e.g. 0.001 for a mesh in millimetres)."""
    mesh_color: tuple[float, float, float, float] = ORANGE
    """Colour of a mesh gate (RGBA)."""
    top_bar: bool = True
    """The bar across the top (False: two free-standing posts, as some qualification gates)."""
    divider: bool = False
    """A middle post splitting the opening in two (the RoboSub gates since 2019)."""

    def __post_init__(self) -> None:
        if self.mesh_path is None:
            if not (self.width > 0 and self.height > 0):
                raise ValueError(f"gate width and height must be > 0, got {self.width} x {self.height}")
            if not 0 < self.tube_diameter < min(self.width, self.height) / 2:
                raise ValueError(f"tube_diameter must lie in (0, {min(self.width, self.height) / 2}), "
                                 f"got {self.tube_diameter}")
            if self.stripe_length < 0:
                raise ValueError(f"stripe_length must be >= 0, got {self.stripe_length}")
        if self.mesh_scale <= 0:
            raise ValueError(f"mesh_scale must be > 0, got {self.mesh_scale}")

    def parts(self) -> list[Part]:
        """The gate's primitives in the gate frame."""
        if self.mesh_path is not None:
            return [load_mesh_part(self.mesh_path, self.mesh_scale, self.mesh_color)]
        d, w, h = self.tube_diameter, self.width, self.height
        r = d / 2.0
        parts: list[Part] = []
        post_len = h - d if self.top_bar else h
        post_centre_z = -h / 2.0 + post_len / 2.0
        posts = [-(w - d) / 2.0, (w - d) / 2.0] + ([0.0] if self.divider else [])
        for y in posts:
            for z0, z1, colour in self._bands(post_len):
                parts.append(cylinder(r, z1 - z0, (0.0, y, post_centre_z - post_len / 2 + (z0 + z1) / 2), colour))
        if self.top_bar:
            bar_z = h / 2.0 - r
            for y0, y1, colour in self._bands(w):
                parts.append(cylinder(r, y1 - y0, (0.0, -w / 2 + (y0 + y1) / 2, bar_z), colour, axis="y"))
        pw, ph = self.panel_size
        if pw > 0 and ph > 0 and self.top_bar:
            parts.append(box((0.01, pw, ph), (0.0, 0.0, h / 2.0 - d - ph / 2.0), self.panel_color))
        return parts

    def _bands(self, length: float) -> list[tuple[float, float, tuple]]:
        if self.stripe_length <= 0:
            return [(0.0, length, self.color_a)]
        n = max(1, int(round(length / self.stripe_length)))
        edges = np.linspace(0.0, length, n + 1)
        return [(float(edges[i]), float(edges[i + 1]), self.color_a if i % 2 == 0 else self.color_b)
                for i in range(n)]

    @property
    def opening(self) -> tuple[float, float]:
        """Width and height of the gate's extent in its plane, m (the box a vehicle aims at)."""
        corners = np.concatenate([p.corners() for p in self.parts()])
        return float(np.ptp(corners[:, 1])), float(np.ptp(corners[:, 2]))


def load_mesh_part(path: str, scale: float, rgba) -> Part:
    """Read a mesh with trimesh; a clear error for a missing or unreadable file."""
    import trimesh

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"gate mesh {str(p)!r} does not exist (expected an OBJ, STL, GLB or PLY file)")
    try:
        mesh = trimesh.load(str(p), force="mesh")
    except Exception as exc:  # trimesh raises many types for bad files
        raise ValueError(f"gate mesh {str(p)!r} could not be read as a mesh: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"gate mesh {str(p)!r} holds no triangles")
    vertices = np.asarray(mesh.vertices, dtype=float) * scale
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if not np.all(np.isfinite(vertices)):
        raise ValueError(f"gate mesh {str(p)!r} has non-finite vertices")
    return Part("mesh", (scale,), (0.0, 0.0, 0.0), tuple(rgba), vertices=vertices, faces=faces)


GATE_PRESETS: dict[str, GateSpec] = {
    "robosub2018": GateSpec(),
    "plain": GateSpec(width=3.0, height=1.5, tube_diameter=0.05, stripe_length=0.0,
                      color_a=(0.95, 0.55, 0.1, 1.0), panel_size=(0.0, 0.0)),
    "small": GateSpec(width=1.5, height=1.0, tube_diameter=0.05, stripe_length=0.25, panel_size=(0.0, 0.0)),
    "divided": GateSpec(divider=True, panel_size=(0.0, 0.0)),
    "posts": GateSpec(width=3.0, height=1.5, tube_diameter=0.05, stripe_length=0.0, top_bar=False,
                      panel_size=(0.0, 0.0)),
}
"""Named gates. ``robosub2018``: the paper's gate. ``plain``: one-colour 3.0 x 1.5 m frame.
``small``: a 1.5 x 1.0 m practice gate. ``divided``: the 2018 frame with a middle post and no
panel. ``posts``: two free-standing orange posts, no bar."""


PALETTES = {
    "orange-black": (ORANGE, BLACK), "orange": (ORANGE, ORANGE), "red-black": ((0.8, 0.08, 0.05, 1.0), BLACK),
    "white-red": (WHITE, (0.8, 0.08, 0.05, 1.0)), "yellow-black": ((0.95, 0.8, 0.1, 1.0), BLACK),
    "grey-pvc": ((0.72, 0.74, 0.75, 1.0), (0.72, 0.74, 0.75, 1.0)), "green-white": ((0.1, 0.55, 0.2, 1.0), WHITE),
}
"""Tube colourings of real competition and practice gates (PVC pipe, tape bands, paint)."""


@dataclass(frozen=True)
class GateFamily:
    """Ranges of a family of tube gates, drawn per image by ``sample`` (``gatevision-datagen
    --gate-family robosub``): the RoboSub gates of several years (the 2018 gate with its panel,
    gates with a middle divider, qualification gates of posts and a bar or posts alone) with
    randomized size, proportions, tube diameter, colours, bands and weathering."""

    width: tuple[float, float] = (1.5, 3.6)
    """Outer width, m."""
    aspect: tuple[float, float] = (0.35, 0.9)
    """Height / width."""
    tube_diameter: tuple[float, float] = (0.03, 0.10)
    palettes: tuple[str, ...] = tuple(PALETTES)
    stripe_prob: float = 0.6
    """Probability of colour bands (their length U(0.15, 0.6) m); else one colour."""
    panel_prob: float = 0.3
    divider_prob: float = 0.25
    no_bar_prob: float = 0.15
    weathering: tuple[float, float] = (0.55, 1.0)
    """Colours scaled by U(lo, hi) towards a dull grey (1: as new)."""

    def __post_init__(self) -> None:
        check_ranges(self, ("width", "aspect", "tube_diameter", "weathering"), low=1e-6)
        unknown = [p for p in self.palettes if p not in PALETTES]
        if unknown or not self.palettes:
            raise ValueError(f"unknown palette(s) {unknown}; known: {', '.join(PALETTES)}")
        check_probabilities(self, ("stripe_prob", "panel_prob", "divider_prob", "no_bar_prob"))

    def sample(self, rng: np.random.Generator) -> GateSpec:
        width = rng.uniform(*self.width)
        height = width * rng.uniform(*self.aspect)
        tube = min(rng.uniform(*self.tube_diameter), 0.2 * min(width, height))
        a, b = PALETTES[self.palettes[int(rng.integers(len(self.palettes)))]]
        wear = rng.uniform(*self.weathering)
        grey = np.array([0.45, 0.45, 0.42])

        def weathered(c):
            rgb = wear * np.asarray(c[:3]) + (1 - wear) * grey
            return (*[float(v) for v in rgb], 1.0)

        stripes = rng.random() < self.stripe_prob
        stripe_length = float(rng.uniform(0.15, 0.6)) if stripes else 0.0
        top_bar = not rng.random() < self.no_bar_prob
        panel = top_bar and rng.random() < self.panel_prob
        divider = rng.random() < self.divider_prob
        return GateSpec(width=float(width), height=float(height), tube_diameter=float(tube),
                        stripe_length=stripe_length, color_a=weathered(a), color_b=weathered(b),
                        panel_size=(0.41, 0.30) if panel else (0.0, 0.0), top_bar=top_bar, divider=divider)


GATE_FAMILIES = {"robosub": GateFamily()}
"""Named gate families for ``--gate-family``."""


def gate_preset(name: str) -> GateSpec:
    """A named gate; an unknown name gets the closest names suggested."""
    try:
        return GATE_PRESETS[name]
    except KeyError:
        close = difflib.get_close_matches(name, GATE_PRESETS, n=3)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise ValueError(f"unknown gate preset {name!r}; known: {', '.join(GATE_PRESETS)}.{hint}") from None
