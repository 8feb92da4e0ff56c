"""The simulated pool: real PyBullet rendering checked against analytic projections."""

import numpy as np
import pytest
import trimesh

from conftest import iou
from gatevision.datagen.scene import mask_box
from gatevision.sim import CameraConfig, GateSpec, Light, PoolWorld, Pose, WaterConfig, gate_preset, project
from gatevision.sim.geometry import look_rotation, rpy_matrix
from gatevision.sim.water import apply_water, sample_water, water_optics


def frontal(world: PoolWorld, distance: float, cfg: CameraConfig, lateral: float = 0.0):
    centre = world.pool.gate_centre("A")
    world.set_gate(Pose.from_yaw(centre, 0.0))
    eye = centre + np.array([-distance, lateral, 0.0])
    yaw, elev = look_rotation(centre - eye)
    camera = Pose.from_matrix(eye, rpy_matrix(0.0, -elev, yaw))
    return camera, world.render(camera, cfg)


@pytest.mark.parametrize("distance", [4.0, 7.0])
def test_mask_box_matches_projected_corners(distance):
    cfg = CameraConfig()
    with PoolWorld(collisions=False) as world:
        camera, frame = frontal(world, distance, cfg)
        uv, in_front = project(world.gate_corners(), camera, cfg)
        assert in_front.all()
        projected = (*uv.min(axis=0), *uv.max(axis=0))
        box = mask_box(frame.segmentation == world.gate_id)
        assert box is not None
        assert iou(box, projected) >= 0.95
        # the gate's 3.2 m width spans the analytic number of pixels: f * W / Z
        f = cfg.height / 2 / np.tan(np.radians(cfg.vfov_deg / 2))
        expected_px = f * 3.2 / (distance - 0.039)
        assert abs((box[2] - box[0]) * cfg.width - expected_px) <= 3


def test_render_1280x720_rescaled_keeps_the_box():
    """The paper renders 1280x720 and rescales (not crops) to 416x416: normalized boxes agree."""
    wide = CameraConfig(render_width=1280, render_height=720)
    with PoolWorld(collisions=False) as world:
        camera, frame = frontal(world, 6.0, wide)
        assert frame.rgb.shape == (720, 1280, 3)
        uv, _ = project(world.gate_corners(), camera, wide)
        box = mask_box(frame.segmentation == world.gate_id)
        assert iou(box, (*uv.min(axis=0), *uv.max(axis=0))) >= 0.95
        # same horizontal extent in metres, wider FOV: the gate covers less of the width
        assert (box[2] - box[0]) < (box[3] - box[1]) * 3.2 / 1.6


def test_occlusion_shrinks_the_mask_box():
    cfg = CameraConfig(width=208, height=208)
    with PoolWorld(collisions=False) as world:
        camera, frame = frontal(world, 6.0, cfg)
        full = mask_box(frame.segmentation == world.gate_id)
        # the slot machine board (1.2 m wide) right in front of the gate's left half
        centre = world.pool.gate_centre("A")
        world.set_props({"slot_machine": Pose.from_yaw(centre + np.array([-2.0, 0.9, 0.0]), 0.0)})
        occluded_frame = world.render(camera, cfg)
        mask = occluded_frame.segmentation == world.gate_id
        occluded = mask_box(mask)
        assert mask.sum() < (frame.segmentation == world.gate_id).sum()
        assert occluded is not None and occluded[2] - occluded[0] <= full[2] - full[0]


def test_mesh_gate_from_obj(tmp_path):
    """A team's own gate from a mesh file renders where its geometry says."""
    bar = trimesh.creation.box(extents=(0.1, 2.0, 0.1))
    bar.apply_translation((0, 0, 0.5))
    posts = [trimesh.creation.box(extents=(0.1, 0.1, 1.0)) for _ in range(2)]
    posts[0].apply_translation((0, -0.95, 0))
    posts[1].apply_translation((0, 0.95, 0))
    path = tmp_path / "gate.obj"
    trimesh.util.concatenate([bar, *posts]).export(path)
    spec = GateSpec(mesh_path=str(path))
    assert spec.opening == pytest.approx((2.0, 1.05), abs=1e-6)  # posts -0.5..0.5, bar top 0.55
    cfg = CameraConfig(width=208, height=208)
    with PoolWorld(gate=spec, collisions=False) as world:
        camera, frame = frontal(world, 4.0, cfg)
        uv, _ = project(world.gate_corners(), camera, cfg)
        box = mask_box(frame.segmentation == world.gate_id)
        assert iou(box, (*uv.min(axis=0), *uv.max(axis=0))) >= 0.95


def test_bad_gate_inputs(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        GateSpec(mesh_path=str(tmp_path / "missing.obj")).parts()
    broken = tmp_path / "broken.stl"
    broken.write_bytes(b"\x00garbage")
    with pytest.raises(ValueError, match="broken.stl"):
        GateSpec(mesh_path=str(broken)).parts()
    with pytest.raises(ValueError, match="robosub2018"):
        gate_preset("robosub2081")
    with pytest.raises(ValueError, match="tube_diameter"):
        GateSpec(tube_diameter=5.0)


def test_two_worlds_in_one_process_are_independent():
    cfg = CameraConfig(width=64, height=64)
    a, b = PoolWorld(collisions=False), PoolWorld(collisions=False)
    try:
        camera, fa = frontal(a, 5.0, cfg)
        b.set_gate(None)
        fb = b.render(camera, cfg)
        assert (fa.segmentation == a.gate_id).any()
        assert not (fb.segmentation == b.gate_id).any()
    finally:
        a.close()
        b.close()
        a.close()  # idempotent


def test_jerlov_coefficients_and_red_lost_first():
    clear = water_optics("solonenko2015:I")
    # c = a + b at 650/550/450 nm from jerlov, matching Solonenko & Mobley (2015) type I
    np.testing.assert_allclose(clear.beta, [0.335, 0.064, 0.022], atol=0.003)
    assert clear.beta[0] > clear.beta[1] > clear.beta[2]  # red dies first in clear water
    ill, hue = clear.at_depth(5.0)
    assert ill[0] < ill[1] and ill[0] < 0.5  # and the light itself has lost red at 5 m
    assert hue.max() == pytest.approx(1.0) and hue[0] < hue[2]  # blue-green veil
    with pytest.raises(ValueError, match="source:type"):
        water_optics("II")
    with pytest.raises(ValueError, match="not available"):
        WaterConfig(types=("williamson2022:I",))
    with pytest.raises(ValueError, match="veil_brightness"):
        WaterConfig(veil_brightness=(0.2, 1.5))


def test_formation_model_matches_the_equation(rng):
    """apply_water with no camera effects is I = J E exp(-beta r) + B (1 - exp(-beta r))."""
    cfg = WaterConfig(types=("williamson2022:II",), noise_sigma=(0, 0), blur_sigma=(0, 0), colour_cast=0.0)
    sample = sample_water(rng, cfg, depth=2.0)
    rgb = np.full((4, 4, 3), 200, dtype=np.uint8)
    ranges = np.full((4, 4), 3.0, dtype=np.float32)
    ranges[2:] = 30.0
    out = apply_water(rgb, ranges, sample, rng)
    lin = ((200 / 255 + 0.055) / 1.055) ** 2.4
    t = np.exp(-np.asarray(sample.beta) * 3.0)
    expected = lin * np.asarray(sample.illumination) * t + np.asarray(sample.veil) * (1 - t)
    enc = np.where(expected <= 0.0031308, 12.92 * expected, 1.055 * expected ** (1 / 2.4) - 0.055) * 255
    np.testing.assert_allclose(out[0, 0].astype(float), enc, atol=1.5)
    # far away only the veiling light is left
    far = np.asarray(sample.veil)
    far_enc = np.where(far <= 0.0031308, 12.92 * far, 1.055 * far ** (1 / 2.4) - 0.055) * 255
    np.testing.assert_allclose(out[3, 3].astype(float), far_enc, atol=2.5)


def test_light_changes_shading():
    cfg = CameraConfig(width=64, height=64)
    with PoolWorld(collisions=False) as world:
        camera, _ = frontal(world, 5.0, cfg)
        dim = world.render(camera, cfg, Light(ambient=0.2, diffuse=0.2)).rgb.mean()
        bright = world.render(camera, cfg, Light(ambient=0.7, diffuse=0.5)).rgb.mean()
        assert bright > dim + 20


@pytest.mark.parametrize("seed", range(4))
def test_coarse_to_fine_raycast_matches_exact(seed):
    from gatevision.sim import shell
    from gatevision.sim.pool import PoolSpec

    rng = np.random.default_rng(seed)
    pool = PoolSpec()
    cfg = CameraConfig(width=160, height=120)
    eye = np.array([rng.uniform(-40, 40), rng.uniform(-25, 25), -rng.uniform(0.3, 3.0)])
    rot = rpy_matrix(rng.uniform(-0.3, 0.3), rng.uniform(-0.6, 0.6), rng.uniform(-np.pi, np.pi))
    dirs = cfg.unit_rays @ rot.T
    t_fast, id_fast = shell.raycast(pool, eye, dirs, shape=(120, 160))
    t_exact, id_exact = shell.raycast_exact(pool, eye, dirs)
    agree = id_fast == id_exact
    assert agree.mean() >= 0.995
    np.testing.assert_allclose(t_fast[agree], t_exact[agree], rtol=1e-4, atol=1e-3)
    assert np.isfinite(t_exact).all() and (t_exact > 0).all()  # a closed pool: every ray ends somewhere
