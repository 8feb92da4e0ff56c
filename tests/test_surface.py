"""Light from above (sim.surface, --randomization full): Snell's window where optics puts it."""

import json

import numpy as np
import pytest

from gatevision.datagen import DatagenConfig, generate
from gatevision.sim import CameraConfig, Light, PoolWorld, Pose
from gatevision.sim.geometry import rpy_matrix
from gatevision.sim.surface import CRITICAL_DEG, SurfaceLight, apply_surface_light


def test_snells_window_is_the_48_6_degree_cone():
    assert CRITICAL_DEG == pytest.approx(np.degrees(np.arcsin(1 / 1.333)), abs=1e-9)
    assert CRITICAL_DEG == pytest.approx(48.6, abs=0.05)
    cfg = CameraConfig(width=128, height=128, vfov_deg=100)
    calm = SurfaceLight(p_window=1.0, ripple=(0.0, 0.0), p_glint=0.0, p_shafts=0.0, depth_dimming=(0.0, 0.0),
                        outside=(0.3, 0.3))
    with PoolWorld(collisions=False) as world:
        cam = Pose.from_matrix(np.array([0.0, 0.0, -2.0]), rpy_matrix(0.0, -np.radians(60.0), 0.0))  # 60 deg up
        frame = world.render(cam, cfg, Light(), extras=True)
    lit = apply_surface_light(frame.rgb, frame, 2.0, (0.3, 0.2, 0.9), np.random.default_rng(0), calm).astype(float)
    zenith = np.degrees(np.arccos(np.clip(frame.ray_up, -1, 1)))
    surface = frame.shell == 0
    inside = surface & (zenith < CRITICAL_DEG - 3)
    outside = surface & (zenith > CRITICAL_DEG + 3)
    assert inside.sum() > 500 and outside.sum() > 500
    assert lit[inside].mean() > 1.8 * lit[outside].mean()  # bright sky in the cone, a dark mirror beyond
    assert np.array_equal(lit[~surface], frame.rgb[~surface].astype(float))  # walls and floor untouched


def test_full_randomization_keeps_the_labels_and_repeats(tmp_path):
    base = dict(n=6, test_n=0, seed=2, camera=CameraConfig(width=96, height=96))
    generate(DatagenConfig(**base), tmp_path / "paper", progress=False)
    generate(DatagenConfig(**base, randomization="full"), tmp_path / "full", progress=False)
    generate(DatagenConfig(**base, randomization="full"), tmp_path / "again", progress=False)

    def boxes(folder):
        return [json.loads(line)["box"] for line in (folder / "manifest.jsonl").read_text().splitlines()]

    assert boxes(tmp_path / "paper") == boxes(tmp_path / "full")  # light, not geometry
    for name in ("000000.jpg", "000002.jpg"):
        a = (tmp_path / "full" / "images" / "train" / name).read_bytes()
        assert a == (tmp_path / "again" / "images" / "train" / name).read_bytes()
        assert a != (tmp_path / "paper" / "images" / "train" / name).read_bytes()
    with pytest.raises(ValueError, match="SurfaceLight.p_window"):
        SurfaceLight(p_window=2.0)


def test_medium_turbidity_and_bubbles():
    from gatevision.sim.medium import MediumEffects, add_bubbles, turbid_range
    from gatevision.sim.water import JERLOV_FULL, WaterConfig, sample_water

    r = np.full((40, 60), 5.0, np.float32)
    always = MediumEffects(p_turbidity=1.0, p_bubbles=1.0)
    scaled = turbid_range(r, np.random.default_rng(0), always)
    assert scaled.std() > 0 and 2.5 <= scaled.min() and scaled.max() <= 10.0
    assert turbid_range(r, np.random.default_rng(0), MediumEffects(p_turbidity=0.0)) is r
    img = np.full((40, 60, 3), 50, np.uint8)
    assert (add_bubbles(img, np.random.default_rng(1), always).astype(int) >= 50).all()
    assert add_bubbles(img, np.random.default_rng(1), always).max() > 50
    for t in JERLOV_FULL:  # every type of the full range is served by jerlov
        sample_water(np.random.default_rng(0), WaterConfig(types=(t,)), 2.0)


def test_pool_texture_tiles_the_walls_in_world_coordinates():
    from gatevision.sim import PoolSpec
    from gatevision.sim.pool_texture import PoolTexture, _grid_lines, apply_pool_texture

    u = np.array([0.0, 0.05, 0.1, 0.151, 0.3])
    assert _grid_lines(u, np.full(5, 0.07), 0.15, 0.01).tolist() == [1, 0, 0, 1, 1]  # lines every 0.15 m
    pool = PoolSpec()
    cfg = CameraConfig(width=96, height=96, vfov_deg=70)
    with PoolWorld(collisions=False) as world:
        cam = Pose.from_matrix(np.array([pool.length / 2 - 3.0, 0.0, -1.0]), rpy_matrix(0.0, np.radians(15), 0.0))
        frame = world.render(cam, cfg, Light(), extras=True)
    tiled = PoolTexture(p_tiles=1.0, p_waterline=0.0, p_depth_marks=0.0, stains=(0.0, 0.0), algae=(0.0, 0.0),
                        p_floor_tiles=1.0)
    out = apply_pool_texture(frame.rgb, frame, np.random.default_rng(0), tiled)
    walls = (frame.shell >= 3) & (frame.shell <= 10)
    assert walls.sum() > 1000
    darker = out[walls].astype(int).sum(-1) < frame.rgb[walls].astype(int).sum(-1)
    assert 0.03 < darker.mean() < 0.5  # grout lines darken a share of the wall, not all of it
    assert np.array_equal(out[frame.shell == 0], frame.rgb[frame.shell == 0])  # the surface is left alone
    with pytest.raises(ValueError, match="pool_texture"):
        DatagenConfig(pool_texture="marble")
