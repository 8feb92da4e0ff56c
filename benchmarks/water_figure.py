"""Figure: the same gate at 3, 6 and 9 m in clear (Jerlov I) and murky (Jerlov II) water.

    python benchmarks/water_figure.py --out docs/water_ranges.png
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np

from gatevision.sim import CameraConfig, Light, PoolWorld, Pose, WaterConfig, apply_water, sample_water
from gatevision.sim.geometry import rpy_matrix, look_rotation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="docs/water_ranges.png")
    args = parser.parse_args()
    cam_cfg = CameraConfig()
    rows = []
    with PoolWorld(collisions=False) as world:
        centre = world.pool.gate_centre("A")
        world.set_gate(Pose.from_yaw(centre, 0.0))
        for wtype in ("solonenko2015:I", "williamson2022:II"):
            tiles = []
            for distance in (3.0, 6.0, 9.0):
                eye = centre + np.array([-distance, 0.0, 0.3])
                yaw, elev = look_rotation(centre - eye)
                camera = Pose.from_matrix(eye, rpy_matrix(0.0, -elev, yaw))
                rng = np.random.default_rng(0)
                water = sample_water(rng, WaterConfig(types=(wtype,), veil_brightness=(0.3, 0.3),
                                                      noise_sigma=(0, 0), blur_sigma=(0.5, 0.5), colour_cast=0.0),
                                     depth=-eye[2])
                frame = world.render(camera, cam_cfg, Light(direction=water.light_direction))
                img = apply_water(frame.rgb, frame.range, water, rng)
                img = cv2.resize(img, (312, 312), interpolation=cv2.INTER_AREA)
                cv2.putText(img, f"{wtype.split(':')[1]} {distance:.0f} m", (6, 22), cv2.FONT_HERSHEY_SIMPLEX,
                            0.6, (255, 255, 255), 1, cv2.LINE_AA)
                tiles.append(img)
            rows.append(np.concatenate(tiles, axis=1))
    cv2.imwrite(args.out, np.concatenate(rows, axis=0)[:, :, ::-1])
    print(args.out)


if __name__ == "__main__":
    main()
