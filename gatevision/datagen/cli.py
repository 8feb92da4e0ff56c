"""``gatevision-datagen``: write a synthetic gate dataset in the YOLO layout."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from gatevision import cliconf, raykit
from gatevision.datagen.config import IMAGE_FORMATS, LOOKS, RANDOMIZATIONS, DatagenConfig, with_look
from gatevision.datagen.runner import Shard, generate
from gatevision.datagen.layout import DatasetMismatchError
from gatevision.datagen.preview import write_preview
from gatevision.datagen.scene import LabelRuleError
from gatevision.sim.camera import CAMERAS
from gatevision.sim.gate import GATE_PRESETS
from gatevision.sim.water import WaterConfig


def _optional(text: str) -> str | None:
    """A flag value where 'none' means None (to clear a value a --config file set)."""
    return None if text.lower() in ("none", "null") else text


def _size(text: str) -> tuple[int, int] | None:
    if text.lower() in ("none", "null"):
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 1280x720, got {text!r}") from None
    return w, h


def build_parser(base: DatagenConfig | None = None) -> argparse.ArgumentParser:
    """The command's flags; their defaults are ``base``'s values (a ``--config`` file's, or
    the paper's)."""
    d = base or DatagenConfig()
    p = argparse.ArgumentParser(
        prog="gatevision-datagen",
        description="Render annotated images of a RoboSub-style gate in a simulated pool (Algorithm 1 of "
                    "Zielinski & Markowska-Kaczmar 2021) and write them in the YOLO layout. Defaults are the "
                    "paper's: 4000 training images (half positive, half noised with props) and 400 test images.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--config", default=None, metavar="FILE", help=cliconf.CONFIG_HELP + " (a dataset's dataset.json)")
    p.add_argument("--look", choices=LOOKS, default=None,
                   help="set every randomization group at once (applied over --config, under the other flags): "
                        "paper: all off, the paper's look; transfer: all on (camera effects, light from above, the "
                        "gate family, hard negatives, random optics and pool textures, in the paper's clear water, "
                        "gates too faint to see redrawn: --min-visibility 1.2 --invisible-gates redraw); mixed: "
                        "transfer with half the images in the paper's look (--paper-share 0.5)")
    p.add_argument("--n", type=int, default=d.n, help="number of training images")
    p.add_argument("--test-n", type=int, default=d.test_n, help="number of test images (0: no test split)")
    p.add_argument("--out", default="datasets/gate", help="output folder")
    p.add_argument("--seed", type=int, default=d.seed, help="base seed; each image derives from (seed, split, index)")
    p.add_argument("--workers", type=int, default=1, help="processes rendering in parallel (use the cores)")
    p.add_argument("--shard", default="0/1", help="i/N: write only the images with index %% N == i "
                   "(N machines with i = 0..N-1 together write exactly one full run)")
    p.add_argument("--gate", default=d.gate, help=f"gate preset: {', '.join(GATE_PRESETS)}")
    p.add_argument("--gate-mesh", type=_optional, default=d.gate_mesh, help="mesh file (OBJ/STL/GLB/PLY; metres, x = normal, y = width, "
                   "z = up, origin at the opening's centre) used instead of --gate")
    p.add_argument("--gate-mesh-scale", type=float, default=d.gate_mesh_scale, help="scale of the mesh to metres")
    p.add_argument("--pool-texture", choices=("plain", "random"), default=d.pool_texture,
                   help="random: tiled or painted walls, tiled or concrete floors, waterline band, depth marks, "
                        "stains, algae (per image)")
    p.add_argument("--hard-negatives", action=argparse.BooleanOptionalAction, default=d.hard_negatives,
                   help="also scatter the pool's other objects: big and small buoys, a torpedo board, a bin, a lane "
                        "rope, a lone tube post and an L of tubes (what a gate is not)")
    p.add_argument("--optics", choices=("fixed", "random"), default=d.optics,
                   help="random: per image a sensor aspect (1, 4:3, 16:9 squeezed to square), a vertical FOV of "
                        "50-75 deg and radial lens distortion, applied before the box is measured")
    p.add_argument("--gate-family", type=_optional, default=d.gate_family, help="draw a new gate per image from a family instead of --gate: "
                   "robosub (sizes, proportions, tube diameters, colours, bands, panel, divider, bar, weathering)")
    p.add_argument("--image-size", type=int, default=d.camera.width, help="output images are SIZE x SIZE")
    render = f"{d.camera.render_width}x{d.camera.render_height}" if d.camera.render_width else None
    p.add_argument("--render-size", type=_size, default=render,
                   help="render at WIDTHxHEIGHT (the paper: 1280x720) and rescale to --image-size ('none': at "
                        "--image-size)")
    p.add_argument("--vfov", type=float, default=d.camera.vfov_deg, help="vertical field of view, degrees")
    camera = next((name for name, aspect in CAMERAS.items() if aspect == d.camera.sensor_aspect), None)
    p.add_argument("--camera", choices=tuple(CAMERAS), default=camera,
                   help="square: a square view; paper: the paper's 16:9 sensor (93.8 deg horizontal at 62 vertical) "
                        "squeezed into the square image, as its 1280x720 frames rescaled to 416x416")
    p.add_argument("--distance", type=float, nargs=2, default=d.distance, metavar=("MIN", "MAX"),
                   help="camera distance from the gate, m")
    p.add_argument("--water-range", choices=("paper", "full"), default=None,
                   help="full: every Jerlov type jerlov serves, oceanic I-III and coastal 1C-7C (instead of "
                        "--water-types); paper: the default types")
    p.add_argument("--water-types", nargs="+", default=list(d.water.types), metavar="SOURCE:TYPE",
                   help="Jerlov water types drawn per image (jerlov sources: williamson2022, solonenko2015, ...)")
    p.add_argument("--min-box-px", type=int, default=d.min_box_px,
                   help="positives whose visible gate box is smaller (either side, output px) are redrawn")
    p.add_argument("--image-format", choices=IMAGE_FORMATS, default=d.image_format, help="image file format")
    p.add_argument("--jpeg-quality", type=int, default=d.jpeg_quality, help="JPEG quality 1-100")
    p.add_argument("--randomization", choices=RANDOMIZATIONS, default=d.randomization,
                   help="paper: the paper's look; camera: plus real-camera effects (exposure, white balance, "
                        "vignetting, chromatic aberration, motion blur, marine snow, caustics, shot+read noise, "
                        "low resolution, JPEG artefacts); full: camera plus light from above (Snell's window, "
                        "sun glint, light shafts, depth dimming)")
    p.add_argument("--camera-fx-off", nargs="*", default=list(d.camera_fx_off), metavar="EFFECT",
                   help="with --randomization camera: effects switched off (exposure, white_balance, vignetting, "
                        "chromatic, motion_blur, snow, caustics, noise, low_res, jpeg)")
    raykit.add_argument(p, "render the images")
    p.add_argument("--ray-retries", type=int, default=3, help="retries of a failed Ray task")
    p.add_argument("--preview", action="store_true", help="also write preview.png: 16 images with their boxes")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a different dataset in --out (only the files this tool writes are removed; a YOLO "
                        "folder without gatevision's dataset.json, e.g. real photos, is never replaced)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    cliconf.add_config_flags(p, DatagenConfig, d, skip=("water.types",), title="DatagenConfig fields")
    return p


def config_from_args(args: argparse.Namespace, base: DatagenConfig | None = None,
                     given: set[str] | None = None) -> DatagenConfig:
    """``base`` (default: the paper's config) with the flags in ``given`` (default: all the
    hand-written ones) and every generated field flag applied."""
    base = base or DatagenConfig()
    given = set(vars(args)) if given is None else given
    top = {k: getattr(args, k) for k in ("n", "test_n", "seed", "gate", "gate_mesh", "gate_mesh_scale", "min_box_px",
                                         "image_format", "jpeg_quality", "randomization", "gate_family", "optics",
                                         "hard_negatives", "pool_texture") if k in given}
    for k in ("distance", "camera_fx_off"):
        if k in given:
            top[k] = tuple(getattr(args, k))
    camera = {}
    if "image_size" in given:
        camera.update(width=args.image_size, height=args.image_size)
    if "vfov" in given:
        camera["vfov_deg"] = args.vfov
    if "render_size" in given:
        render_w, render_h = args.render_size if args.render_size else (None, None)
        camera.update(render_width=render_w, render_height=render_h)
    if "camera" in given and args.camera is not None:
        camera["sensor_aspect"] = CAMERAS[args.camera]
    water = {}
    if "water_range" in given and args.water_range == "full":
        from gatevision.sim.water import JERLOV_FULL

        water["types"] = JERLOV_FULL
    elif "water_range" in given and args.water_range == "paper":
        water["types"] = WaterConfig().types
    elif "water_types" in given:
        water["types"] = tuple(args.water_types)
    cfg = replace(base, **top, camera=replace(base.camera, **camera), water=replace(base.water, **water))
    return cliconf.apply_config_flags(cfg, args)


def load_config(path: str, argv=()) -> DatagenConfig:
    """A saved datagen config: a dataset's ``dataset.json`` (its ``config``) or a bare config
    file (.json or .yaml); a relative ``gate_mesh`` is found as ``cliconf.resolve_relative`` finds it."""
    data = cliconf.read_config_file(path)
    if isinstance(data.get("config"), dict) and "format" in data:
        data = data["config"]
    return cliconf.config_from_dict(DatagenConfig, cliconf.resolve_relative_keys(data, path, {"gate_mesh": "file"}, argv))


def parse(argv: list[str] | None) -> tuple[DatagenConfig, argparse.Namespace]:
    """(config, parsed flags) of a command line."""
    argv = list(sys.argv[1:] if argv is None else argv)
    path = cliconf.config_path(argv)
    base = load_config(path, argv) if path else DatagenConfig()
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--look", choices=LOOKS, default=None)
    look = pre.parse_known_args(argv)[0].look
    if look is not None:
        base = with_look(base, look)
    parser = build_parser(base)
    args = parser.parse_args(argv)
    return config_from_args(args, base, cliconf.given_dests(parser, argv)), args


def main(argv: list[str] | None = None) -> int:
    try:
        cfg, args = parse(argv)
        shard = Shard.parse(args.shard)
        summary = generate(cfg, args.out, workers=args.workers, shard=shard, overwrite=args.overwrite,
                           progress=not args.no_progress, ray=args.ray, ray_retries=args.ray_retries)
        if args.preview:
            summary["preview"] = str(write_preview(args.out))
    except (ValueError, FileNotFoundError, DatasetMismatchError, cliconf.ConfigFileError, LabelRuleError, raykit.RayUnavailableError,
            raykit.RayTasksFailed) as exc:
        print(f"gatevision-datagen: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
