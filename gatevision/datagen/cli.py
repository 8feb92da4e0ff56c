"""``gatevision-datagen``: write a synthetic gate dataset in the YOLO layout."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from gatevision import raykit
from gatevision.datagen.config import IMAGE_FORMATS, RANDOMIZATIONS, DatagenConfig
from gatevision.datagen.runner import Shard, generate
from gatevision.datagen.layout import DatasetMismatchError
from gatevision.datagen.preview import write_preview
from gatevision.datagen.scene import LabelRuleError
from gatevision.sim.camera import CAMERAS, CameraConfig
from gatevision.sim.gate import GATE_PRESETS
from gatevision.sim.water import WaterConfig


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 1280x720, got {text!r}") from None
    return w, h


def build_parser() -> argparse.ArgumentParser:
    d = DatagenConfig()
    p = argparse.ArgumentParser(
        prog="gatevision-datagen",
        description="Render annotated images of a RoboSub-style gate in a simulated pool (Algorithm 1 of "
                    "Zielinski & Markowska-Kaczmar 2021) and write them in the YOLO layout. Defaults are the "
                    "paper's: 4000 training images (half positive, half noised with props) and 400 test images.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--n", type=int, default=d.n, help="number of training images")
    p.add_argument("--test-n", type=int, default=d.test_n, help="number of test images (0: no test split)")
    p.add_argument("--out", default="datasets/gate", help="output folder")
    p.add_argument("--seed", type=int, default=d.seed, help="base seed; each image derives from (seed, split, index)")
    p.add_argument("--workers", type=int, default=1, help="processes rendering in parallel (use the cores)")
    p.add_argument("--shard", default="0/1", help="i/N: write only the images with index %% N == i "
                   "(N machines with i = 0..N-1 together write exactly one full run)")
    p.add_argument("--gate", default=d.gate, help=f"gate preset: {', '.join(GATE_PRESETS)}")
    p.add_argument("--gate-mesh", default=None, help="mesh file (OBJ/STL/GLB/PLY; metres, x = normal, y = width, "
                   "z = up, origin at the opening's centre) used instead of --gate")
    p.add_argument("--gate-mesh-scale", type=float, default=d.gate_mesh_scale, help="scale of the mesh to metres")
    p.add_argument("--pool-texture", choices=("plain", "random"), default="plain",
                   help="random: tiled or painted walls, tiled or concrete floors, waterline band, depth marks, "
                        "stains, algae (per image)")
    p.add_argument("--hard-negatives", action="store_true",
                   help="also scatter the pool's other objects: big and small buoys, a torpedo board, a bin, a lane "
                        "rope, a lone tube post and an L of tubes (what a gate is not)")
    p.add_argument("--optics", choices=("fixed", "random"), default="fixed",
                   help="random: per image a sensor aspect (1, 4:3, 16:9 squeezed to square), a vertical FOV of "
                        "50-75 deg and radial lens distortion, applied before the box is measured")
    p.add_argument("--gate-family", default=None, help="draw a new gate per image from a family instead of --gate: "
                   "robosub (sizes, proportions, tube diameters, colours, bands, panel, divider, bar, weathering)")
    p.add_argument("--image-size", type=int, default=d.camera.width, help="output images are SIZE x SIZE")
    p.add_argument("--render-size", type=_size, default=None,
                   help="render at WIDTHxHEIGHT (the paper: 1280x720) and rescale to --image-size")
    p.add_argument("--vfov", type=float, default=d.camera.vfov_deg, help="vertical field of view, degrees")
    p.add_argument("--camera", choices=tuple(CAMERAS), default="square",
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
    p.add_argument("--camera-fx-off", nargs="+", default=[], metavar="EFFECT",
                   help="with --randomization camera: effects switched off (exposure, white_balance, vignetting, "
                        "chromatic, motion_blur, snow, caustics, noise, low_res, jpeg)")
    raykit.add_argument(p, "render the images")
    p.add_argument("--ray-retries", type=int, default=3, help="retries of a failed Ray task")
    p.add_argument("--preview", action="store_true", help="also write preview.png: 16 images with their boxes")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a different dataset in --out (only the files this tool writes are removed)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def config_from_args(args: argparse.Namespace) -> DatagenConfig:
    render_w, render_h = args.render_size if args.render_size else (None, None)
    camera = CameraConfig(width=args.image_size, height=args.image_size, vfov_deg=args.vfov,
                          render_width=render_w, render_height=render_h, sensor_aspect=CAMERAS[args.camera])
    types = tuple(args.water_types)
    if args.water_range == "full":
        from gatevision.sim.water import JERLOV_FULL

        types = JERLOV_FULL
    elif args.water_range == "paper":
        types = WaterConfig().types
    water = replace(WaterConfig(), types=types)
    return DatagenConfig(n=args.n, test_n=args.test_n, seed=args.seed, gate=args.gate, gate_mesh=args.gate_mesh,
                         gate_mesh_scale=args.gate_mesh_scale, distance=tuple(args.distance),
                         min_box_px=args.min_box_px, image_format=args.image_format,
                         jpeg_quality=args.jpeg_quality, camera=camera, water=water,
                         randomization=args.randomization, camera_fx_off=tuple(args.camera_fx_off),
                         gate_family=args.gate_family, optics=args.optics, hard_negatives=args.hard_negatives,
                         pool_texture=args.pool_texture)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        cfg = config_from_args(args)
        shard = Shard.parse(args.shard)
        summary = generate(cfg, args.out, workers=args.workers, shard=shard, overwrite=args.overwrite,
                           progress=not args.no_progress, ray=args.ray, ray_retries=args.ray_retries)
        if args.preview:
            summary["preview"] = str(write_preview(args.out))
    except (ValueError, FileNotFoundError, DatasetMismatchError, LabelRuleError, raykit.RayUnavailableError,
            raykit.RayTasksFailed) as exc:
        print(f"gatevision-datagen: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
