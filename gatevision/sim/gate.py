"""The gate: the RoboSub 2018 gate, a gate from parameters, or a gate from a mesh file.

Gate frame: origin at the centre of the opening, x along the gate's normal (the direction
a vehicle passes through it), y along its width, z up.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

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
        post_len = h - d
        post_centre_z = -h / 2.0 + post_len / 2.0
        for y in (-(w - d) / 2.0, (w - d) / 2.0):
            for z0, z1, colour in self._bands(post_len):
                parts.append(cylinder(r, z1 - z0, (0.0, y, post_centre_z - post_len / 2 + (z0 + z1) / 2), colour))
        bar_z = h / 2.0 - r
        for y0, y1, colour in self._bands(w):
            parts.append(cylinder(r, y1 - y0, (0.0, -w / 2 + (y0 + y1) / 2, bar_z), colour, axis="y"))
        pw, ph = self.panel_size
        if pw > 0 and ph > 0:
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
}
"""Named gates. ``robosub2018``: the paper's gate. ``plain``: one-colour 3.0 x 1.5 m frame.
``small``: a 1.5 x 1.0 m practice gate."""


def gate_preset(name: str) -> GateSpec:
    """A named gate; an unknown name gets the closest names suggested."""
    try:
        return GATE_PRESETS[name]
    except KeyError:
        close = difflib.get_close_matches(name, GATE_PRESETS, n=3)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise ValueError(f"unknown gate preset {name!r}; known: {', '.join(GATE_PRESETS)}.{hint}") from None
