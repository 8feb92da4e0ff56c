"""The shared simulated pool: geometry, gate, props, camera, PyBullet world, water optics.

Never imports torch, gymnasium or any later stage.
"""

from gatevision.sim.camera import CameraConfig, camera_pose, project
from gatevision.sim.gate import GATE_PRESETS, GateSpec, gate_preset
from gatevision.sim.geometry import Pose
from gatevision.sim.pool import QUARTERS, PoolSpec
from gatevision.sim.props import PROPS
from gatevision.sim.water import WaterConfig, WaterSample, apply_water, sample_water, water_optics
from gatevision.sim.world import Frame, Light, PoolWorld

__all__ = [
    "CameraConfig", "camera_pose", "project", "GATE_PRESETS", "GateSpec", "gate_preset", "Pose",
    "QUARTERS", "PoolSpec", "PROPS", "WaterConfig", "WaterSample", "apply_water", "sample_water",
    "water_optics", "Frame", "Light", "PoolWorld",
]
