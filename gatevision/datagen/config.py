"""Configuration of the dataset generator (Algorithm 1 of the paper, Sec. 4.2)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from gatevision.sim.camera import CameraConfig
from gatevision.sim.gate import GateSpec, gate_preset
from gatevision.sim.pool import PoolSpec
from gatevision.sim.water import WaterConfig

INVISIBLE_GATES = ("negative", "redraw")
"""What ``DatagenConfig.invisible_gates`` does with a positive below ``min_contrast`` or
``min_visibility``."""
RANDOMIZATIONS = ("paper", "camera", "full")
IMAGE_FORMATS = ("jpg", "png")
LOOKS = ("paper", "transfer", "mixed")
"""Named sets of the randomization groups (:func:`with_look`, ``gatevision-datagen --look``)."""


@dataclass(frozen=True)
class DatagenConfig:
    """Everything that decides a dataset's bytes. Two runs with equal configs write equal
    files; the generator refuses to mix images of two configs in one folder.

    Defaults are the paper's (Sec. 4.2): 4000 training images, half positive, half of all
    noised with other props, a 400-image test split; camera 3-9 m from the gate, aimed at
    it with +-20 deg on each rotation axis (PAPER.md, "What the paper's own simulator did").
    """

    n: int = 4000
    """Training images (paper: 2000 positive + 2000 negative)."""
    test_n: int = 400
    """Test images (paper: 400)."""
    seed: int = 0
    """Base seed; image (split, index) draws from SeedSequence([seed, split, index])."""
    gate: str = "robosub2018"
    """Gate preset name (see gatevision.sim.gate.GATE_PRESETS); ignored when gate_mesh is set."""
    gate_mesh: str | None = None
    """Path of a mesh file (OBJ/STL/GLB/PLY) for a team's own gate."""
    gate_mesh_scale: float = 1.0
    """Scale of the mesh's coordinates to metres."""
    distance: tuple[float, float] = (3.0, 9.0)
    """Camera distance from the gate centre, m (Unity project: 3-9 m)."""
    bearing_deg: float = 60.0
    """Largest angle between the camera's bearing and the gate's normal, deg."""
    camera_depth: tuple[float, float] = (0.5, 6.0)
    """Camera depth below the surface, m."""
    aim_jitter_deg: float = 20.0
    """Deviation added to yaw, pitch and roll of a camera aimed at the gate, deg (paper: 20)."""
    away_yaw_deg: tuple[float, float] = (70.0, 290.0)
    """Yaw away from the gate for 'gate out of view' negatives, deg."""
    gate_jitter: float = 1.0
    """Gate position jitter per axis, m (Unity project: +-1 m)."""
    gate_yaw_jitter_deg: float = 5.0
    """Gate yaw jitter, deg (Unity project: +-5 deg), plus a coin-flip 180 deg turn."""
    prop_radius: float = 4.0
    """Props are placed 0..prop_radius m around the gate centre (Unity project: 0-4 m)."""
    prop_clearance: float = 1.0
    """Smallest distance of a prop's centre from the camera, m."""
    object_negatives: float = 0.0
    """Share of the 'gate removed' negatives whose camera is re-aimed at one of the image's other
    objects (a hard negative when the image has one, else a noise object), ``object_distance`` m
    from it at any bearing, framed as a photo of it would be. Issue 9's real negatives are photos
    of the pool's other task objects (buoys, boards, bins); the paper's negatives are the gate's
    own view with the gate removed, where such objects are seldom large. The choice draws from
    its own random stream: 0 (the default) leaves every image as it was."""
    object_distance: tuple[float, float] = (1.5, 5.0)
    """Camera distance from the framed object of ``object_negatives``, m."""
    min_box_px: int = 6
    """Labelling rule: a positive's visible gate (mask box) must be at least this many output
    pixels wide AND high; smaller draws are redrawn (same random stream), never labelled."""
    min_contrast: float = 0.0
    """Labelling rule for murky water (off at 0: the paper's geometric labels): a positive whose
    gate is not visible in the finished image, i.e. whose apparent contrast (the largest over
    channels of |mean over the gate's pixels - mean over a ring around them| / 255, after
    water, noise and camera effects) is below this, is handled by ``invisible_gates``. In
    murky water (coastal Jerlov 3C-7C, oceanic III) a gate 6-9 m away is otherwise labelled
    where the image shows only haze. 0.007 is the value chosen by eye on
    ``docs/visibility_labels.png`` (``scripts/visibility_grid.py``): the gates lost in the
    haze measure <= 0.0003, the faint ones a person can make out from about 0.004 up, and
    between them the measure is noisy."""
    min_visibility: float = 0.0
    """Labelling rule for the randomized looks (off at 0): a positive is rendered and finished a
    second time without its gate (same scene, water, light and camera draws: with the rule on,
    shot noise is drawn stream-stable and glints from the bare view's surface, so the pair
    differs only where the gate is), and one whose
    gate changes the image by less than this many times the clutter it sits in (signal /
    clutter, :func:`gatevision.datagen.scene.gate_visibility`) is handled by
    ``invisible_gates``. ``min_contrast``'s ring measure was calibrated on the paper's plain
    look; under caustics, noise, particles and vignetting the ring differs from the gate without
    any gate being visible, and thin tubes blurred away still pass it. Costs a second render
    per positive."""
    paper_share: float = 0.0
    """Share of the images (each drawn on its image's own stream) rendered in the paper's look
    (:func:`with_look` ``'paper'``) whatever the other randomization fields say: a mixed
    dataset, randomized for the real pool yet holding the look the navigation env renders.
    0 (the default): every image in this config's look."""
    invisible_gates: str = "negative"
    """With ``min_contrast`` or ``min_visibility``: 'negative' writes an invisible gate's image
    as a negative (empty label; the manifest keeps the gate's pose and ``invisible: true``), so
    the water types keep their share of the images and the detector learns that haze holds no
    box; 'redraw' draws the scene again like a too-small positive (water included, so murky
    types become rarer among the positives; under ``min_visibility`` a gate family also draws
    a new gate, as a thin one may be invisible from every distance)."""
    max_tries: int = 50
    """Redraws allowed per image before generation stops with an error naming the image."""
    image_format: str = "jpg"
    """Image file format: jpg (quality below) or png (lossless, about 6x larger)."""
    jpeg_quality: int = 95
    """JPEG quality, 1-100."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    water: WaterConfig = field(default_factory=WaterConfig)
    pool: PoolSpec = field(default_factory=PoolSpec)
    randomization: str = "paper"
    """``paper``: today's look (the paper's experiments); ``camera``: plus the real-camera
    effects of ``sim.camera_fx`` (exposure and white balance errors, vignetting, chromatic
    aberration, motion blur, marine snow, caustics, shot + read noise, low resolution, JPEG
    artefacts); ``full``: ``camera`` plus the light from above of ``sim.surface`` (Snell's
    window, sun glint, light shafts, depth dimming) and the medium of ``sim.medium``
    (turbidity varying across the view, bubbles). The default stays ``paper`` until the
    transfer to real photos is measured (issue 9)."""

    pool_texture: str = "plain"
    """'plain': the shell's flat colours; 'random': per image tiled or painted walls, tiled or
    concrete floors, a waterline band, depth marks, stains and algae (``sim.pool_texture``)."""
    hard_negatives: bool = False
    """Add the pool's other objects (``sim.props.HARD_NEGATIVES``: big and small buoys, a
    torpedo board, a bin, a lane rope, a lone tube post and an L of tubes) to the noise
    objects scattered around the gate."""
    optics: str = "fixed"
    """'fixed': the one ``camera``; 'random': per image a sensor aspect (1, 4:3, 16:9, squeezed
    into the square image), a vertical FOV of 50-75 deg and radial lens distortion
    (``sim.lens``), applied to the frame before the box is measured (labels stay exact)."""
    gate_family: str | None = None
    """Draw a new gate per image from this family (``sim.gate.GATE_FAMILIES``, e.g. 'robosub':
    sizes, proportions, tube diameters, colours, bands, panel, divider, bar, weathering)
    instead of the one ``gate``; None: the one gate."""
    camera_fx_off: tuple[str, ...] = ()
    """With ``randomization='camera'``: effects switched off (names of ``CAMERA_EFFECTS``),
    e.g. for the ablation of ``scripts/sim2real_ablation.py``."""

    def __post_init__(self) -> None:
        for name in ("n", "test_n"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ValueError(f"{name} must be an integer, got {value!r}")
        if self.n < 1:
            raise ValueError(f"n (training images) must be >= 1, got {self.n}")
        if self.test_n < 0:
            raise ValueError(f"test_n must be >= 0, got {self.test_n}")
        if not 0 < self.distance[0] <= self.distance[1]:
            raise ValueError(f"distance must be (low, high) with 0 < low <= high, got {self.distance}")
        if not 0 <= self.camera_depth[0] <= self.camera_depth[1]:
            raise ValueError(f"camera_depth must be (low, high) with 0 <= low <= high, got {self.camera_depth}")
        if self.camera_depth[1] >= self.pool.deep_depth:
            raise ValueError(f"camera_depth {self.camera_depth} reaches the floor at {self.pool.deep_depth} m")
        if not 0 <= self.bearing_deg < 90:
            raise ValueError(f"bearing_deg must lie in [0, 90), got {self.bearing_deg}")
        if self.min_box_px < 1:
            raise ValueError(f"min_box_px must be >= 1, got {self.min_box_px}")
        if self.max_tries < 1:
            raise ValueError(f"max_tries must be >= 1, got {self.max_tries}")
        if not 0.0 <= self.min_contrast < 1.0:
            raise ValueError(f"min_contrast must lie in [0, 1), got {self.min_contrast}")
        if not 0.0 <= self.min_visibility < float("inf"):
            raise ValueError(f"min_visibility must be a finite number >= 0, got {self.min_visibility}")
        if not 0.0 <= self.object_negatives <= 1.0:
            raise ValueError(f"object_negatives must be a share in [0, 1], got {self.object_negatives}")
        d = self.object_distance
        if not (isinstance(d, (tuple, list)) and len(d) == 2
                and all(isinstance(v, (int, float)) and math.isfinite(v) for v in d)
                and self.prop_clearance <= d[0] <= d[1]):
            raise ValueError(f"object_distance must be (low, high), finite, with prop_clearance ({self.prop_clearance}) "
                             f"<= low <= high, got {d!r}")
        if not 0.0 <= self.paper_share <= 1.0:
            raise ValueError(f"paper_share must lie in [0, 1], got {self.paper_share}")
        if self.invisible_gates not in INVISIBLE_GATES:
            raise ValueError(f"invisible_gates must be one of {INVISIBLE_GATES}, got {self.invisible_gates!r}")
        if self.image_format not in IMAGE_FORMATS:
            raise ValueError(f"image_format must be one of {IMAGE_FORMATS}, got {self.image_format!r}")
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must lie in 1..100, got {self.jpeg_quality}")
        if self.randomization not in RANDOMIZATIONS:
            raise ValueError(f"randomization must be one of {RANDOMIZATIONS}, got {self.randomization!r}")
        from gatevision.sim.camera_fx import CAMERA_EFFECTS

        unknown = [e for e in self.camera_fx_off if e not in CAMERA_EFFECTS]
        if unknown:
            raise ValueError(f"unknown camera effect(s) {unknown}; known: {', '.join(CAMERA_EFFECTS)}")
        self.gate_spec()  # unknown preset / unreadable mesh fail here, naming the input
        if self.pool_texture not in ("plain", "random"):
            raise ValueError(f"pool_texture must be 'plain' or 'random', got {self.pool_texture!r}")
        if self.optics not in ("fixed", "random"):
            raise ValueError(f"optics must be 'fixed' or 'random', got {self.optics!r}")
        if self.gate_family is not None:
            from gatevision.sim.gate import GATE_FAMILIES

            if self.gate_family not in GATE_FAMILIES:
                raise ValueError(f"unknown gate family {self.gate_family!r}; known: {', '.join(GATE_FAMILIES)}")
            if self.gate_mesh is not None:
                raise ValueError("gate_family and gate_mesh exclude each other (a family draws tube gates)")

    def gate_spec(self) -> GateSpec:
        if self.gate_mesh is not None:
            spec = GateSpec(mesh_path=self.gate_mesh, mesh_scale=self.gate_mesh_scale)
            spec.parts()  # reads the mesh: a clear error now rather than in a worker
            return spec
        return gate_preset(self.gate)

    def prop_names(self) -> tuple[str, ...]:
        """The props of the generator's world (their order fixes the noise objects' draws)."""
        from gatevision.sim.props import HARD_NEGATIVES, PROPS

        return tuple(PROPS) + (tuple(HARD_NEGATIVES) if self.hard_negatives else ())

    def camera_effects(self):
        """The camera effects of this randomization (None for ``paper``)."""
        from gatevision.sim.camera_fx import CameraEffects

        if self.randomization not in ("camera", "full"):
            return None
        # under the visibility rule both renders of a pair must draw the same noise
        return dataclasses.replace(CameraEffects(), **{f"p_{e}": 0.0 for e in self.camera_fx_off},
                                   stable_noise=self.min_visibility > 0)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for key, default in (("randomization", "paper"), ("camera_fx_off", ()), ("gate_family", None),
                             ("optics", "fixed"), ("hard_negatives", False), ("pool_texture", "plain"),
                             ("min_contrast", 0.0), ("min_visibility", 0.0), ("paper_share", 0.0),
                             ("invisible_gates", "negative"), ("object_negatives", 0.0),
                             ("object_distance", (1.5, 5.0))):
            if d[key] == default:  # added later: left out at its default, so older datasets resume
                del d[key]
        if d["camera"].get("sensor_aspect") is None:
            del d["camera"]["sensor_aspect"]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "DatagenConfig":
        """A saved config (``dataset.json``'s ``config``) back; unknown keys are an error."""
        from gatevision.cliconf import config_from_dict

        return config_from_dict(cls, data)


def with_look(cfg: DatagenConfig, look: str) -> DatagenConfig:
    """``cfg`` with every randomization group set by a named look (the other fields kept):

    - ``paper``: each group off, the paper's look (Sec. 4.2): one RoboSub 2018 gate, plain
      pool, fixed optics, the four default water types, no camera or surface effects;
    - ``transfer``: each group on, the set the sim-to-real ablation calls ``all``
      (``scripts/sim2real_ablation.py``): camera effects and light from above
      (``randomization='full'``), the RoboSub gate family, hard negatives, random optics, random
      pool textures, the paper's clear water types with visibility-aware labels
      (``min_visibility`` 1.2: a gate that changes the image by less than the clutter it sits in
      is drawn again, ``invisible_gates='redraw'``): the candidate for real pools, since the
      field's synthetic-only detectors that transfer cover the real variation in the renderer
      (RESEARCH.md). Not a default: it renders 8.5 images/s with 2 workers at 416 (the
      generator's target is >= 60) and costs the ``cpu`` detector some quality on the paper's
      look, which the navigation env renders (docs/RESULTS.md, "Sim-to-real ablation, session 12");
    - ``mixed``: ``transfer`` with half the images in the paper's look (``paper_share`` 0.5).
    """

    if look == "paper":
        return dataclasses.replace(cfg, randomization="paper", gate_family=None, hard_negatives=False, optics="fixed",
                                   pool_texture="plain", water=dataclasses.replace(cfg.water, types=WaterConfig().types),
                                   min_contrast=0.0, min_visibility=0.0, invisible_gates="negative", paper_share=0.0,
                                   camera_fx_off=())
    if look in ("transfer", "mixed"):
        return dataclasses.replace(cfg, randomization="full", gate_family="robosub", gate_mesh=None, hard_negatives=True,
                                   optics="random", pool_texture="random",
                                   water=dataclasses.replace(cfg.water, types=WaterConfig().types), min_contrast=0.0,
                                   min_visibility=1.2, invisible_gates="redraw", paper_share=0.5 if look == "mixed" else 0.0,
                                   camera_fx_off=())
    raise ValueError(f"unknown look {look!r}; choose from {', '.join(LOOKS)}")
