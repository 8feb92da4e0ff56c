"""Algorithm 1 for one image: draw a scene from (seed, split, index), render it, label it.

For k = 1..n: reset; put the camera relative to the gate; add noise objects; aim the
camera at the gate with small random deviations; compute the box; collect the image.
The box is tight and occlusion-aware: it bounds the gate's visible pixels in PyBullet's
segmentation mask (the paper's simulator projected the gate's 3-D box corners instead).
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass

import cv2
import numpy as np

from gatevision.datagen.config import DatagenConfig
from gatevision.sim.camera import REFERENCE_WIDTH, project
from gatevision.sim.camera_fx import apply_camera_effects
from gatevision.sim.geometry import Pose, look_rotation, rpy_matrix
from gatevision.sim.scene import GateSiteRanges, draw_gate_site, scatter_props
from gatevision.sim.shell import SURFACE
from gatevision.sim.water import apply_water, sample_water
from gatevision.sim.world import Light, PoolWorld

SPLITS = {"train": 0, "test": 1}
KINDS = ("positive", "negative_removed", "negative_away", "negative_object")
"""``negative_object``: a 'gate removed' negative re-aimed at another object (``DatagenConfig.object_negatives``)."""


class LabelRuleError(RuntimeError):
    """No draw of an image satisfied its labelling rule within ``max_tries``."""


def image_kind(index: int) -> tuple[str, bool]:
    """Fixed design of the split, by index: even = positive, odd = negative; noised
    alternates every two images; negatives alternate 'gate removed' (the paper's) and
    'gate out of view' every four. Any n gives halves to within one image."""
    noised = (index // 2) % 2 == 0
    if index % 2 == 0:
        return "positive", noised
    return ("negative_removed" if (index // 4) % 2 == 0 else "negative_away"), noised


def image_rng(seed: int, split: str, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), SPLITS[split], int(index)]))


@dataclass
class Draw:
    quarter: str
    gate: Pose
    gate_flipped: bool
    camera: Pose
    camera_rpy_deg: tuple[float, float, float]
    props: dict[str, Pose]


def draw_scene(rng: np.random.Generator, cfg: DatagenConfig, kind: str, noised: bool,
               prop_names: tuple[str, ...]) -> Draw:
    pool = cfg.pool
    site = draw_gate_site(rng, pool, GateSiteRanges(jitter=cfg.gate_jitter, yaw_jitter_deg=cfg.gate_yaw_jitter_deg))
    quarter, site_yaw, centre, flipped, gate = site.quarter, site.site_yaw, site.centre, site.flipped, site.pose

    distance = rng.uniform(*cfg.distance)
    bearing = site_yaw + np.radians(rng.uniform(-cfg.bearing_deg, cfg.bearing_deg))
    depth = rng.uniform(*cfg.camera_depth)
    eye = np.array([centre[0] - distance * np.cos(bearing), centre[1] - distance * np.sin(bearing), -depth])
    yaw, elevation = look_rotation(centre - eye)
    jitter = np.radians(cfg.aim_jitter_deg)
    if kind == "negative_away":
        yaw += np.radians(rng.uniform(*cfg.away_yaw_deg))
    else:
        yaw += rng.uniform(-jitter, jitter)
    elevation += rng.uniform(-jitter, jitter)
    roll = rng.uniform(-jitter, jitter)
    camera = Pose.from_matrix(eye, rpy_matrix(roll, -elevation, yaw))

    props = scatter_props(rng, centre, eye, prop_names, pool, radius=cfg.prop_radius,
                          clearance=cfg.prop_clearance) if noised else {}
    rpy = (float(np.degrees(roll)), float(np.degrees(elevation)), float(np.degrees(yaw)))
    return Draw(quarter, gate, flipped, camera, rpy, props)


def frame_object(rng: np.random.Generator, cfg: DatagenConfig, draw: Draw) -> tuple[Draw, str] | None:
    """``draw`` with its camera re-aimed at one of its props (a hard negative when there is one,
    ``sim.props.HARD_NEGATIVES``), ``cfg.object_distance`` m away at a random bearing and a depth
    near the object's, within ``cfg.camera_depth``; aim deviations half of ``aim_jitter_deg``; props
    closer than ``prop_clearance`` to the new camera are left out. None when it has no props."""
    from gatevision.sim.props import HARD_NEGATIVES

    if not draw.props:
        return None
    names = sorted(draw.props)
    hard = [n for n in names if n in HARD_NEGATIVES]
    name = (hard or names)[int(rng.integers(len(hard or names)))]
    target = np.asarray(draw.props[name].position, dtype=float)
    d, b = rng.uniform(*cfg.object_distance), rng.uniform(0.0, 2 * np.pi)
    shallowest = min(max(cfg.camera_depth[0], 0.3), cfg.camera_depth[1])  # 0.3 m under the surface, within the range
    z = np.clip(target[2] + rng.uniform(-1.0, 1.0), -cfg.camera_depth[1], -shallowest)
    eye = np.array([target[0] + d * np.cos(b), target[1] + d * np.sin(b), z])
    yaw, elevation = look_rotation(target - eye)
    jitter = np.radians(cfg.aim_jitter_deg / 2)
    yaw, elevation, roll = yaw + rng.uniform(-jitter, jitter), elevation + rng.uniform(-jitter, jitter), \
        rng.uniform(-jitter, jitter)
    props = {k: v for k, v in draw.props.items()
             if k == name or np.linalg.norm(np.asarray(v.position) - eye) >= cfg.prop_clearance}
    rpy = (float(np.degrees(roll)), float(np.degrees(elevation)), float(np.degrees(yaw)))
    camera = Pose.from_matrix(eye, rpy_matrix(roll, -elevation, yaw))
    return Draw(draw.quarter, draw.gate, draw.gate_flipped, camera, rpy, props), name


def mask_box(mask: np.ndarray) -> tuple[float, float, float, float] | None:
    """Normalized (x0, y0, x1, y1) bounding the True pixels, or None."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    return (cols[0] / w, rows[0] / h, (cols[-1] + 1) / w, (rows[-1] + 1) / h)


def in_view_fraction(world: PoolWorld, draw: Draw, cfg: DatagenConfig, camera=None) -> float | None:
    """Share of the gate's projected 3-D box that lies inside the image (None if part of
    the gate is behind the camera; lens distortion is not accounted for)."""
    uv, in_front = project(world.gate_corners(), draw.camera, camera or cfg.camera)
    if not in_front.all():
        return None
    x0, y0 = uv.min(axis=0)
    x1, y1 = uv.max(axis=0)
    full = (x1 - x0) * (y1 - y0)
    clipped = max(0.0, min(x1, 1) - max(x0, 0)) * max(0.0, min(y1, 1) - max(y0, 0))
    return float(clipped / full) if full > 0 else None


def _finish(frame, cfg: DatagenConfig, split: str, index: int, depth: float, water,
            rng: np.random.Generator, glint_surface: np.ndarray | None = None) -> np.ndarray:
    """The rendered frame -> the finished image at the output size: pool texture, light from
    above, water, bubbles, camera effects (each on its own stream but the water's and the
    camera's, which continue the image's). ``glint_surface``: see ``apply_surface_light``;
    with ``min_visibility`` the shot noise is drawn stream-stable (``DatagenConfig.camera_effects``),
    so a with/without-gate pair differs only where the gate is."""
    out_w, out_h = cfg.camera.width, cfg.camera.height
    scale = cfg.camera.render_size[0] / REFERENCE_WIDTH
    lit, ranges, mrng = frame.rgb, frame.range, None
    if cfg.pool_texture == "random":  # own stream, like the light effects
        from gatevision.sim.pool_texture import apply_pool_texture

        trng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), SPLITS[split], int(index), 11]))
        lit = apply_pool_texture(lit, frame, trng)
    if cfg.randomization == "full":  # own streams: the scene and the camera effects keep their draws
        from gatevision.sim.medium import turbid_range
        from gatevision.sim.surface import apply_surface_light

        srng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), SPLITS[split], int(index), 7]))
        lit = apply_surface_light(lit, frame, depth, water.light_direction, srng, glint_surface=glint_surface)
        mrng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), SPLITS[split], int(index), 9]))
        ranges = turbid_range(frame.range, mrng)
    image = apply_water(lit, ranges, water, rng, scale=scale)
    if mrng is not None:
        from gatevision.sim.medium import add_bubbles

        image = add_bubbles(image, mrng)
    if (image.shape[1], image.shape[0]) != (out_w, out_h):
        image = cv2.resize(image, (out_w, out_h), interpolation=cv2.INTER_AREA)
    fx = cfg.camera_effects()
    if fx is not None:  # drawn after everything else: the scene of a seed does not change
        image = apply_camera_effects(image, fx, rng)
    return image


def gate_contrast(image: np.ndarray, mask: np.ndarray, ring_px: int = 4) -> float:
    """Apparent contrast of the gate in a finished image: the largest over channels of
    |mean over the gate's pixels - mean over a ring ``ring_px`` output pixels wide around
    them| / 255. ``mask`` is the gate's render-size mask (resized to the image here)."""
    h, w = image.shape[:2]
    m = mask.astype(np.uint8)
    if m.shape != (h, w):
        m = (cv2.resize(m.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA) >= 0.5).astype(np.uint8)
    if not m.any():
        return 0.0
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * ring_px + 1, 2 * ring_px + 1))
    ring = (cv2.dilate(m, kernel) > 0) & (m == 0)
    if not ring.any():
        return 0.0
    img = image.astype(np.float64)
    diff = np.abs(img[m > 0].mean(axis=0) - img[ring].mean(axis=0))
    return float(diff.max() / 255.0)


EYE_FLOOR = 0.01
"""About 2.5 grey levels: ``gate_visibility``'s floor under the clutter (chosen by eye with
``scripts/visibility_grid.py --measure visibility``: gates of a 0.01-0.016 mean change on flat
water were not visible, those of 0.02 and up were)."""


@functools.lru_cache(maxsize=8)
def _paper_look(cfg: DatagenConfig) -> DatagenConfig:
    from gatevision.datagen.config import with_look

    return with_look(cfg, "paper")


def gate_visibility(image: np.ndarray, bare: np.ndarray, mask: np.ndarray, ring_px: int = 4,
                    detail_sigma: float = 2.0) -> tuple[float, float, float]:
    """How visible the gate is in a finished image, from the same image rendered and finished
    without the gate (``bare``: same scene, same water, light, noise and camera draws, so
    everything but the gate cancels in the difference; ``make_image`` makes sure of it). Returns ``(signal, clutter, ratio)``:

    - ``signal``: the mean over the gate's footprint (``mask`` resized to the image, dilated by
      one pixel to hold what blur spreads) of the largest-over-channels |image - bare| / 255,
      less its mean over the ring (what the gate changes elsewhere: auto-exposure and white
      balance follow the whole image), at least 0;
    - ``clutter``: the standard deviation over the footprint and a ring ``ring_px`` wide around
      it of the bare image's detail (grey level minus its Gaussian blur of ``detail_sigma``
      px, / 255): sensor noise, caustics, particles, texture, what a faint gate must stand
      out from;
    - ``ratio`` = signal / (clutter + :data:`EYE_FLOOR`): the gate's change over the clutter it
      hides in (the floor: on a flat, noiseless background a change of a few grey levels is
      not seen either).

    Unlike :func:`gate_contrast` it does not mistake the clutter itself for the gate, and it
    sees a thin tube that blur or a small image has averaged away."""
    h, w = image.shape[:2]
    m = mask.astype(np.float32)
    if m.shape != (h, w):
        m = cv2.resize(m, (w, h), interpolation=cv2.INTER_AREA)
    m = (m > 0.2).astype(np.uint8)
    if not m.any():
        return 0.0, 0.0, 0.0
    foot = cv2.dilate(m, np.ones((3, 3), np.uint8)) > 0
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * ring_px + 1, 2 * ring_px + 1))
    around = cv2.dilate(foot.astype(np.uint8), kernel) > 0
    diff = np.abs(image.astype(np.float32) - bare.astype(np.float32)).max(axis=2) / 255.0
    ring = around & ~foot
    signal = max(0.0, float(diff[foot].mean()) - (float(diff[ring].mean()) if ring.any() else 0.0))
    grey = cv2.cvtColor(bare, cv2.COLOR_RGB2GRAY).astype(np.float32)
    detail = (grey - cv2.GaussianBlur(grey, (0, 0), detail_sigma)) / 255.0
    clutter = float(detail[around].std())
    return signal, clutter, signal / (clutter + EYE_FLOOR)


def make_image(world: PoolWorld, cfg: DatagenConfig, split: str, index: int) -> tuple[np.ndarray, dict]:
    """Render and label image ``index`` of ``split``. Returns the RGB uint8 image at the
    output size and its manifest record (with ``box`` = [cx, cy, w, h] or None)."""
    kind, noised = image_kind(index)
    rng = image_rng(cfg.seed, split, index)
    framed = None  # the name of the object a re-aimed negative frames
    # its own stream, so the share moves no other draw; a framed object needs the noise objects
    if kind == "negative_removed" and cfg.object_negatives > 0 and np.random.default_rng(
            np.random.SeedSequence([int(cfg.seed), SPLITS[split], int(index), 17])).random() < cfg.object_negatives:
        kind, noised = "negative_object", True
    look = None
    if cfg.paper_share > 0:  # its own stream: the image's draws do not depend on the share
        look = "randomized"
        if np.random.default_rng(np.random.SeedSequence([int(cfg.seed), SPLITS[split], int(index), 13])).random() \
                < cfg.paper_share:
            look, cfg = "paper", _paper_look(cfg)
            if world.gate_spec != cfg.gate_spec():  # a family gate of an earlier image
                world.set_gate_spec(cfg.gate_spec())
    gate_spec = None

    def new_gate():  # a family draws a new gate per image (no draw at all without a family)
        from gatevision.sim.gate import GATE_FAMILIES

        spec = GATE_FAMILIES[cfg.gate_family].sample(rng)
        world.set_gate_spec(spec)
        return spec

    if cfg.gate_family is not None:
        gate_spec = new_gate()
    out_w, out_h = cfg.camera.width, cfg.camera.height
    camera, optics = cfg.camera, None
    if cfg.optics == "random":  # its own stream: the scene keeps its draws
        from gatevision.sim.lens import distort_frame, draw_optics

        optics = draw_optics(np.random.default_rng(np.random.SeedSequence([int(cfg.seed), SPLITS[split], int(index), 5])))
        camera = optics.camera(cfg.camera)
    extras = cfg.randomization == "full" or cfg.pool_texture == "random"  # the light and texture effects' inputs
    for tries in range(1, cfg.max_tries + 1):
        draw = draw_scene(rng, cfg, "negative_removed" if kind == "negative_object" else kind, noised,
                          tuple(world.prop_ids) if look != "paper" else cfg.prop_names())
        if kind == "negative_object":
            aimed = frame_object(rng, cfg, draw)
            if aimed is None:  # no prop found room: draw again
                continue
            draw, framed = aimed
        world.set_gate(None if kind in ("negative_removed", "negative_object") else draw.gate)
        world.set_props(draw.props)
        depth = -draw.camera.position[2]
        water = sample_water(rng, cfg.water, depth)
        light = Light(direction=water.light_direction, ambient=0.5 * water.light_intensity,
                      diffuse=0.4 * water.light_intensity, specular=0.05)
        frame = world.render(draw.camera, camera, light, extras=extras)
        if optics is not None:
            frame = distort_frame(frame, optics.k1)
        mask = frame.segmentation == world.gate_id
        box = mask_box(mask)
        if kind == "positive":
            ok = box is not None and (box[2] - box[0]) * out_w >= cfg.min_box_px \
                and (box[3] - box[1]) * out_h >= cfg.min_box_px
        elif kind == "negative_away":
            ok = box is None
        else:
            ok = True
        if not ok:
            continue
        bare, glints = None, None
        if cfg.min_visibility > 0 and kind == "positive":  # the same view without the gate
            world.set_gate(None)
            bare = world.render(draw.camera, camera, light, extras=extras)
            world.set_gate(draw.gate)
            if optics is not None:
                bare = distort_frame(bare, optics.k1)
            glints = None if bare.shell is None else bare.shell == SURFACE  # both draw the same glints
            bare_rng = copy.deepcopy(rng)  # and the same water and camera draws
        image = _finish(frame, cfg, split, index, depth, water, rng, glint_surface=glints)
        contrast, visibility, invisible, unseen = None, None, False, False
        if cfg.min_contrast > 0 and kind == "positive":
            contrast = gate_contrast(image, mask)
            invisible = contrast < cfg.min_contrast
        if bare is not None:
            visibility = gate_visibility(image, _finish(bare, cfg, split, index, depth, water, bare_rng,
                                                        glint_surface=glints), mask)
            unseen = visibility[2] < cfg.min_visibility
            invisible = invisible or unseen
        if invisible and cfg.invisible_gates == "redraw":
            if unseen and cfg.gate_family is not None:  # a gate too thin to see from here: a new gate too
                gate_spec = new_gate()
            continue
        break
    else:
        raise LabelRuleError(
            f"{split} image {index} ({kind}): no draw in {cfg.max_tries} tries met its labelling rule "
            f"(positives: visible gate >= {cfg.min_box_px} px each side"
            f"{f' and contrast >= {cfg.min_contrast}' if cfg.min_contrast and cfg.invisible_gates == 'redraw' else ''}"
            f"{f' and visibility >= {cfg.min_visibility}' if cfg.min_visibility and cfg.invisible_gates == 'redraw' else ''}"
            f"; 'away' negatives: no gate pixel). "
            f"Widen the sampling ranges or raise max_tries"
            f"{' (thin gates vanish in small images: a larger image size, or invisible_gates=negative)' if cfg.min_visibility and cfg.invisible_gates == 'redraw' else ''}.")
    positive = kind == "positive" and not invisible
    record = {
        "split": split, "index": index, "seed": cfg.seed, "kind": kind, "positive": positive, "noised": noised,
        "tries": tries, "quarter": draw.quarter, **({"look": look} if look is not None else {}),
        **({"framed_object": framed} if framed is not None else {}),
        "gate_pose": None if kind in ("negative_removed", "negative_object") else
        {**draw.gate.to_dict(), "flipped": draw.gate_flipped},
        "camera_pose": {**draw.camera.to_dict(), "rpy_deg": [round(v, 4) for v in draw.camera_rpy_deg]},
        "props": {name: pose.to_dict() for name, pose in sorted(draw.props.items())},
        "water": water.to_dict(),
        "box": None, "box_xyxy": None,
        **({"gate_spec": {k: v for k, v in gate_spec.__dict__.items() if not k.startswith("mesh")}}
           if gate_spec is not None else {}),
        **({"optics": optics.to_dict()} if optics is not None else {}),
        "mask_pixels": int(mask.sum()) if kind == "positive" else 0,
        "visible_fraction": None,
        **({"contrast": None if contrast is None else round(contrast, 4), "invisible": invisible}
           if cfg.min_contrast > 0 else {}),
        **({"visibility": None if visibility is None else [round(v, 4) for v in visibility], "invisible": invisible}
           if cfg.min_visibility > 0 else {}),
    }
    if positive:
        x0, y0, x1, y1 = box
        record["box"] = [round((x0 + x1) / 2, 6), round((y0 + y1) / 2, 6), round(x1 - x0, 6), round(y1 - y0, 6)]
        record["box_xyxy"] = [round(v, 6) for v in box]
        fraction = in_view_fraction(world, draw, cfg, camera)
        record["visible_fraction"] = None if fraction is None else round(fraction, 4)
    return image, record
